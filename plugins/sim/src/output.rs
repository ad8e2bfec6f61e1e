//! Writing a capture to files: what `hairloop sim render` produces.

use hairloop_api::{Observation, StageError};
use std::f32::consts::TAU;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

fn io_err(path: &Path, e: impl std::fmt::Display) -> StageError {
    StageError::runtime(format!("cannot write {}: {e}", path.display()))
}

/// Writes an 8-bit RGB or grey PNG, or a 16-bit grey one (`data` big-endian, as PNG stores it).
fn write_png(
    path: &Path,
    width: usize,
    height: usize,
    colour: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<(), StageError> {
    let file = File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), width as u32, height as u32);
    enc.set_color(colour);
    enc.set_depth(depth);
    let mut w = enc.write_header().map_err(|e| io_err(path, e))?;
    w.write_image_data(data).map_err(|e| io_err(path, e))?;
    w.finish().map_err(|e| io_err(path, e))
}

/// Hue wheel colour of a directed angle (red = image-right, then clockwise on screen: down is
/// chartreuse-green, left cyan, up violet).
pub fn wheel(angle: f32) -> [u8; 3] {
    let h = (angle.rem_euclid(TAU) / TAU) * 6.0;
    let x = 1.0 - ((h % 2.0) - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// Writes rgb.png, depth.png (16-bit millimetres), mask.png, orientation.png (colour wheel of
/// the directed ground truth orientation), landmarks.json and intrinsics.json into `out`.
pub fn write_observation(obs: &Observation, out: &Path) -> Result<Vec<PathBuf>, StageError> {
    std::fs::create_dir_all(out).map_err(|e| io_err(out, e))?;
    let (w, h) = (obs.rgb.width(), obs.rgb.height());
    let mut written = Vec::new();

    let path = out.join("rgb.png");
    let data: Vec<u8> = obs.rgb.data().iter().flatten().copied().collect();
    write_png(
        &path,
        w,
        h,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        &data,
    )?;
    written.push(path);

    let path = out.join("depth.png");
    let data: Vec<u8> = obs
        .depth
        .data()
        .iter()
        .flat_map(|&z| {
            let mm = if z.is_finite() && z > 0.0 {
                (z * 1000.0).round().min(65535.0) as u16
            } else {
                0
            };
            mm.to_be_bytes()
        })
        .collect();
    write_png(
        &path,
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &data,
    )?;
    written.push(path);

    if let Some(gt) = &obs.ground_truth {
        let path = out.join("mask.png");
        let data: Vec<u8> = gt
            .hair_mask
            .data()
            .iter()
            .map(|&m| if m { 255 } else { 0 })
            .collect();
        write_png(
            &path,
            w,
            h,
            png::ColorType::Grayscale,
            png::BitDepth::Eight,
            &data,
        )?;
        written.push(path);

        let path = out.join("orientation.png");
        let data: Vec<u8> = gt
            .orientation
            .angle
            .data()
            .iter()
            .zip(gt.hair_mask.data())
            .flat_map(|(&a, &m)| if m { wheel(a) } else { [0, 0, 0] })
            .collect();
        write_png(
            &path,
            w,
            h,
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            &data,
        )?;
        written.push(path);
    }

    let path = out.join("landmarks.json");
    let lm = obs.landmarks.clone().unwrap_or_default();
    let text = serde_json::to_string_pretty(&lm).map_err(|e| io_err(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| io_err(&path, e))?;
    written.push(path);

    let path = out.join("intrinsics.json");
    let text = serde_json::to_string_pretty(&obs.intrinsics).map_err(|e| io_err(&path, e))?;
    std::fs::write(&path, text + "\n").map_err(|e| io_err(&path, e))?;
    written.push(path);
    Ok(written)
}
