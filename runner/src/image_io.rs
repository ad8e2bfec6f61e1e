//! Image files (PNG, JPEG) to and from the api's grids.

use hairloop_api::{Grid, RgbImage};
use image::ExtendedColorType;
use std::path::Path;

/// Writes an 8-bit RGB image; the format follows the extension (`.png`, `.jpg`).
pub fn write_rgb(path: &Path, img: &RgbImage) -> Result<(), String> {
    save(
        path,
        img.data().as_flattened(),
        img.width(),
        img.height(),
        ExtendedColorType::Rgb8,
    )
}

/// Writes an 8-bit grey image.
pub fn write_gray(path: &Path, img: &Grid<u8>) -> Result<(), String> {
    save(
        path,
        img.data(),
        img.width(),
        img.height(),
        ExtendedColorType::L8,
    )
}

/// The grid's bytes as they are (no copy), in the format the extension names.
fn save(
    path: &Path,
    pixels: &[u8],
    width: usize,
    height: usize,
    colour: ExtendedColorType,
) -> Result<(), String> {
    image::save_buffer(path, pixels, width as u32, height as u32, colour)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Reads an image (PNG or JPEG, any colour type) as 8-bit RGB (`hairloop_camera`'s reader, the
/// frames' own, with its size limit).
pub fn read_rgb(path: &Path) -> Result<RgbImage, String> {
    hairloop_camera::frame::read_rgb(path).map_err(|e| e.to_string())
}

/// Reads a mask file: non-zero is inside (`hairloop_camera`'s reader, the frames' own).
pub fn read_mask(path: &Path) -> Result<Grid<bool>, String> {
    hairloop_camera::frame::read_mask(path).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_round_trips_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let img = Grid::from_fn(5, 3, |x, y| [x as u8 * 40, y as u8 * 80, 7]);
        let p = dir.path().join("a.png");
        write_rgb(&p, &img).unwrap();
        assert_eq!(read_rgb(&p).unwrap(), img);
        std::fs::write(dir.path().join("bad.png"), b"not a png").unwrap();
        let e = read_rgb(&dir.path().join("bad.png")).unwrap_err();
        assert!(e.contains("bad.png"), "{e}");
    }
}
