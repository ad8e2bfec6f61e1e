//! The myCobot 280 M5 serial protocol: frames `FE FE LEN CMD payload FA` with
//! `LEN = len(payload) + 2`, values as big-endian int16 (coordinates mm × 10 and degrees × 100).

/// Command bytes (as in Elephant Robotics' pymycobot).
pub mod cmd {
    pub const POWER_ON: u8 = 0x10;
    pub const POWER_OFF: u8 = 0x11;
    pub const IS_POWER_ON: u8 = 0x12;
    pub const GET_ANGLES: u8 = 0x20;
    pub const SEND_ANGLES: u8 = 0x22;
    pub const GET_COORDS: u8 = 0x23;
    pub const SEND_COORDS: u8 = 0x25;
    pub const STOP: u8 = 0x29;
    pub const IS_IN_POSITION: u8 = 0x2A;
    pub const IS_MOVING: u8 = 0x2B;

    /// A readable name for messages.
    pub fn name(c: u8) -> &'static str {
        match c {
            POWER_ON => "POWER_ON",
            POWER_OFF => "POWER_OFF",
            IS_POWER_ON => "IS_POWER_ON",
            GET_ANGLES => "GET_ANGLES",
            SEND_ANGLES => "SEND_ANGLES",
            GET_COORDS => "GET_COORDS",
            SEND_COORDS => "SEND_COORDS",
            STOP => "STOP",
            IS_IN_POSITION => "IS_IN_POSITION",
            IS_MOVING => "IS_MOVING",
            _ => "UNKNOWN",
        }
    }
}

pub const HEADER: u8 = 0xFE;
pub const FOOTER: u8 = 0xFA;

/// Coordinate mode byte of SEND_COORDS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Joint-interpolated.
    Angular = 0,
    /// Straight line in Cartesian space.
    Linear = 1,
}

/// One decoded frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub cmd: u8,
    pub payload: Vec<u8>,
}

impl Frame {
    pub fn new(cmd: u8, payload: Vec<u8>) -> Self {
        Frame { cmd, payload }
    }

    /// The frame's bytes on the wire. Payloads longer than 253 bytes cannot be framed; none of
    /// the protocol's are longer than 14.
    pub fn encode(&self) -> Vec<u8> {
        debug_assert!(self.payload.len() <= 253);
        let mut out = Vec::with_capacity(self.payload.len() + 5);
        out.extend_from_slice(&[HEADER, HEADER, (self.payload.len() + 2) as u8, self.cmd]);
        out.extend_from_slice(&self.payload);
        out.push(FOOTER);
        out
    }
}

/// Why a value cannot be put on the wire.
#[derive(Clone, Debug, PartialEq)]
pub struct EncodeError(pub String);

impl std::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

fn to_i16(v: f64, scale: f64, what: &str) -> Result<[u8; 2], EncodeError> {
    let s = (v * scale).round();
    if !s.is_finite() || s < i16::MIN as f64 || s > i16::MAX as f64 {
        return Err(EncodeError(format!(
            "{what} = {v} does not fit the protocol's int16"
        )));
    }
    Ok((s as i16).to_be_bytes())
}

/// Coordinates `[x, y, z (mm), rx, ry, rz (degrees)]` as 12 bytes.
pub fn encode_coords(c: &[f64; 6]) -> Result<Vec<u8>, EncodeError> {
    let names = ["x", "y", "z", "rx", "ry", "rz"];
    let mut out = Vec::with_capacity(12);
    for (i, v) in c.iter().enumerate() {
        let scale = if i < 3 { 10.0 } else { 100.0 };
        out.extend_from_slice(&to_i16(*v, scale, names[i])?);
    }
    Ok(out)
}

/// Joint angles in degrees as 12 bytes.
pub fn encode_angles(a: &[f64; 6]) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(12);
    for (i, v) in a.iter().enumerate() {
        out.extend_from_slice(&to_i16(*v, 100.0, &format!("joint {}", i + 1))?);
    }
    Ok(out)
}

fn decode6(bytes: &[u8], scales: [f64; 6]) -> Option<[f64; 6]> {
    if bytes.len() != 12 {
        return None;
    }
    let mut out = [0.0; 6];
    for i in 0..6 {
        out[i] = i16::from_be_bytes([bytes[2 * i], bytes[2 * i + 1]]) as f64 / scales[i];
    }
    Some(out)
}

/// The inverse of [`encode_coords`].
pub fn decode_coords(bytes: &[u8]) -> Option<[f64; 6]> {
    decode6(bytes, [10.0, 10.0, 10.0, 100.0, 100.0, 100.0])
}

/// The inverse of [`encode_angles`].
pub fn decode_angles(bytes: &[u8]) -> Option<[f64; 6]> {
    decode6(bytes, [100.0; 6])
}

/// SEND_COORDS: coordinates, speed (1–100), mode.
pub fn send_coords(c: &[f64; 6], speed: u8, mode: Mode) -> Result<Frame, EncodeError> {
    let mut p = encode_coords(c)?;
    p.push(speed.clamp(1, 100));
    p.push(mode as u8);
    Ok(Frame::new(cmd::SEND_COORDS, p))
}

/// IS_IN_POSITION for coordinates (flag 1) or joint angles (flag 0).
pub fn is_in_position(values: &[f64; 6], coords: bool) -> Result<Frame, EncodeError> {
    let mut p = if coords {
        encode_coords(values)?
    } else {
        encode_angles(values)?
    };
    p.push(coords as u8);
    Ok(Frame::new(cmd::IS_IN_POSITION, p))
}

/// A frame without payload (queries, STOP, POWER_ON).
pub fn bare(c: u8) -> Frame {
    Frame::new(c, Vec::new())
}

/// Payload length of each reply the firmware sends.
pub const REPLY_SHAPES: &[(u8, usize)] = &[
    (cmd::IS_POWER_ON, 1),
    (cmd::GET_ANGLES, 12),
    (cmd::GET_COORDS, 12),
    (cmd::IS_IN_POSITION, 1),
    (cmd::IS_MOVING, 1),
];

/// Payload length of each request the host sends.
pub const REQUEST_SHAPES: &[(u8, usize)] = &[
    (cmd::POWER_ON, 0),
    (cmd::POWER_OFF, 0),
    (cmd::IS_POWER_ON, 0),
    (cmd::GET_ANGLES, 0),
    (cmd::SEND_ANGLES, 13),
    (cmd::GET_COORDS, 0),
    (cmd::SEND_COORDS, 14),
    (cmd::STOP, 0),
    (cmd::IS_IN_POSITION, 13),
    (cmd::IS_MOVING, 0),
];

/// A resynchronising frame parser over a byte stream.
///
/// It accepts only frames of the shapes it is given (command byte and payload length), so an
/// echo of the host's own request (same command, other length), a frame of another command and
/// any garbage are skipped one byte at a time until a well-formed frame of a known shape starts.
/// It never waits on more than the longest known frame, so garbage cannot stall it.
#[derive(Clone, Debug)]
pub struct FrameParser {
    shapes: &'static [(u8, usize)],
    buf: Vec<u8>,
    /// Bytes dropped while resynchronising, for diagnostics.
    pub skipped: usize,
}

impl FrameParser {
    pub fn new(shapes: &'static [(u8, usize)]) -> Self {
        FrameParser {
            shapes,
            buf: Vec::new(),
            skipped: 0,
        }
    }

    /// A parser for what the firmware sends.
    pub fn replies() -> Self {
        Self::new(REPLY_SHAPES)
    }

    /// A parser for what the host sends (the emulator's side).
    pub fn requests() -> Self {
        Self::new(REQUEST_SHAPES)
    }

    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Forgets buffered bytes (before a new request, so stale bytes cannot answer it).
    pub fn clear(&mut self) {
        self.buf.clear();
    }

    fn payload_len(&self, c: u8) -> Option<usize> {
        self.shapes.iter().find(|(k, _)| *k == c).map(|(_, n)| *n)
    }

    /// The next complete frame of a known shape, or `None` until more bytes arrive.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            // drop everything before the first possible header
            match self.buf.iter().position(|b| *b == HEADER) {
                Some(i) => self.skip(i),
                None => {
                    let n = self.buf.len();
                    self.skip(n);
                    return None;
                }
            }
            if self.buf.len() < 4 {
                // a header so far is all there is: wait, unless it is already wrong
                if self.buf.len() >= 2 && self.buf[1] != HEADER {
                    self.skip(1);
                    continue;
                }
                return None;
            }
            let (second, len, c) = (self.buf[1], self.buf[2] as usize, self.buf[3]);
            let expected = self.payload_len(c);
            if second != HEADER || expected.map(|n| n + 2) != Some(len) {
                self.skip(1);
                continue;
            }
            let total = 3 + len;
            if self.buf.len() < total {
                return None;
            }
            if self.buf[total - 1] != FOOTER {
                self.skip(1);
                continue;
            }
            let payload = self.buf[4..total - 1].to_vec();
            self.buf.drain(..total);
            return Some(Frame { cmd: c, payload });
        }
    }

    fn skip(&mut self, n: usize) {
        self.skipped += n;
        self.buf.drain(..n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn send_coords_frame_has_the_known_bytes() {
        let f = send_coords(&[150.0, -50.5, 200.0, -175.0, 0.0, -90.0], 50, Mode::Linear).unwrap();
        assert_eq!(
            f.encode(),
            vec![
                0xFE, 0xFE, 0x10, 0x25, 0x05, 0xDC, 0xFE, 0x07, 0x07, 0xD0, 0xBB, 0xA4, 0x00, 0x00,
                0xDC, 0xD8, 0x32, 0x01, 0xFA
            ]
        );
    }

    #[test]
    fn queries_and_replies_round_trip() {
        assert_eq!(
            bare(cmd::IS_MOVING).encode(),
            vec![0xFE, 0xFE, 0x02, 0x2B, 0xFA]
        );
        assert_eq!(bare(cmd::STOP).encode(), vec![0xFE, 0xFE, 0x02, 0x29, 0xFA]);
        let c = [12.3, -45.6, 78.9, 179.99, -0.5, 33.33];
        let bytes = encode_coords(&c).unwrap();
        let back = decode_coords(&bytes).unwrap();
        for i in 0..6 {
            assert!((back[i] - c[i]).abs() < 0.006);
        }
        assert!(encode_coords(&[5000.0, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
        assert!(encode_coords(&[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]).is_err());
        let q = is_in_position(&c, true).unwrap();
        assert_eq!(q.payload.len(), 13);
        assert_eq!(*q.payload.last().unwrap(), 1);
    }

    #[test]
    fn parser_skips_echoes_and_garbage() {
        let mut p = FrameParser::replies();
        let reply = Frame::new(cmd::IS_MOVING, vec![1]).encode();
        let mut stream = bare(cmd::IS_MOVING).encode(); // the request echoed back
        stream.extend_from_slice(&[0x00, 0xFE, 0x13, 0xFE, 0xFE, 0x40]); // garbage, a bad header
        stream.extend_from_slice(&reply);
        // fed one byte at a time
        let mut got = Vec::new();
        for b in stream {
            p.push(&[b]);
            while let Some(f) = p.next_frame() {
                got.push(f);
            }
        }
        assert_eq!(got, vec![Frame::new(cmd::IS_MOVING, vec![1])]);
        assert!(p.skipped > 0);
    }
}
