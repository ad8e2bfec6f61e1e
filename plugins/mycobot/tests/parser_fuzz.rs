//! Property tests of the reply parser over arbitrary byte streams.

use hairloop_mycobot::protocol::{Frame, FrameParser, REPLY_SHAPES};
use proptest::prelude::*;

/// A well-formed reply of one of the known shapes.
fn reply() -> impl Strategy<Value = Frame> {
    (
        0..REPLY_SHAPES.len(),
        proptest::collection::vec(any::<u8>(), 12),
    )
        .prop_map(|(i, bytes)| {
            let (c, n) = REPLY_SHAPES[i];
            Frame::new(c, bytes[..n].to_vec())
        })
}

/// Runs the parser over `stream` fed in chunks of the given sizes.
fn parse(stream: &[u8], chunks: &[usize]) -> Vec<Frame> {
    let mut p = FrameParser::replies();
    let mut out = Vec::new();
    let mut rest = stream;
    let mut sizes = chunks.iter().cycle();
    while !rest.is_empty() {
        let n = (*sizes.next().unwrap_or(&1)).clamp(1, rest.len());
        p.push(&rest[..n]);
        rest = &rest[n..];
        while let Some(f) = p.next_frame() {
            out.push(f);
        }
    }
    out
}

fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Arbitrary bytes: no panic, and every frame reported is present, whole, in the stream.
    #[test]
    fn arbitrary_bytes_never_panic_nor_invent_frames(
        stream in proptest::collection::vec(any::<u8>(), 0..400),
        chunks in proptest::collection::vec(1usize..40, 1..8),
    ) {
        for f in parse(&stream, &chunks) {
            prop_assert!(contains(&stream, &f.encode()), "{f:?} not in the stream");
        }
    }

    /// Frames mixed with garbage that has no header byte: exactly the frames, in order,
    /// however the stream is chunked.
    #[test]
    fn frames_amid_garbage_are_all_recovered_in_order(
        parts in proptest::collection::vec(
            (proptest::collection::vec(any::<u8>().prop_filter("no header", |b| *b != 0xFE), 0..20), reply()),
            0..12,
        ),
        tail in proptest::collection::vec(any::<u8>().prop_filter("no header", |b| *b != 0xFE), 0..20),
        chunks in proptest::collection::vec(1usize..40, 1..8),
    ) {
        let mut stream = Vec::new();
        let mut sent = Vec::new();
        for (garbage, frame) in &parts {
            stream.extend_from_slice(garbage);
            stream.extend_from_slice(&frame.encode());
            sent.push(frame.clone());
        }
        stream.extend_from_slice(&tail);
        prop_assert_eq!(parse(&stream, &chunks), sent);
    }

    /// Frames amid arbitrary garbage (headers included): every frame reported is one that was
    /// sent, in the order sent (a subsequence), and a frame after a clean gap is never lost.
    #[test]
    fn frames_amid_arbitrary_garbage_are_a_subsequence_of_those_sent(
        parts in proptest::collection::vec((proptest::collection::vec(any::<u8>(), 0..30), reply()), 1..10),
        chunks in proptest::collection::vec(1usize..40, 1..8),
    ) {
        let mut stream = Vec::new();
        let mut sent = Vec::new();
        for (garbage, frame) in &parts {
            stream.extend_from_slice(garbage);
            stream.extend_from_slice(&frame.encode());
            sent.push(frame.clone());
        }
        let got = parse(&stream, &chunks);
        let mut it = sent.iter();
        for f in &got {
            prop_assert!(it.any(|s| s == f), "{:?} was not sent (or out of order)", f);
        }
        // the last frame follows at most 30 garbage bytes; a garbage header can swallow at
        // most the longest frame (17 bytes), so a clean run of 17 non-header bytes before it
        // guarantees it is found
        let mut clean = stream[..stream.len() - sent.last().unwrap().encode().len()].to_vec();
        clean.extend_from_slice(&[0u8; 17]);
        clean.extend_from_slice(&sent.last().unwrap().encode());
        let again = parse(&clean, &chunks);
        prop_assert_eq!(again.last(), sent.last());
    }
}
