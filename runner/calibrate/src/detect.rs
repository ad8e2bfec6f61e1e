//! Finding the board's inner corners in an image (OpenCV's sector-based detector), in the
//! board frame's order (see [`crate::board`]).

use crate::board::Board;
use crate::cv;
use hairloop_api::RgbImage;
use opencv::core::{Mat, Point2f, Size, Vector};

/// Pixel positions of the board's inner corners, row by row; an error says why none were found.
pub fn find_corners(image: &RgbImage, board: &Board) -> Result<Vec<[f64; 2]>, String> {
    let (w, h) = (image.width(), image.height());
    let gray = gray(image);
    let mat =
        Mat::new_rows_cols_with_data(h as i32, w as i32, &gray).map_err(cv("wrap an image"))?;
    let mut found: Vector<Point2f> = Vector::new();
    let flags = opencv::calib3d::CALIB_CB_NORMALIZE_IMAGE
        | opencv::calib3d::CALIB_CB_EXHAUSTIVE
        | opencv::calib3d::CALIB_CB_ACCURACY;
    let size = Size::new(board.cols as i32, board.rows as i32);
    let ok = opencv::calib3d::find_chessboard_corners_sb(&mat, size, &mut found, flags)
        .map_err(cv("look for the board"))?;
    if !ok || found.len() != board.corner_count() {
        return Err(format!(
            "no {}×{} chessboard (inner corners) found: is the whole board in view, sharp and \
             evenly lit, and is the size right?",
            board.cols, board.rows
        ));
    }
    let mut corners: Vec<[f64; 2]> = found.iter().map(|p| [p.x as f64, p.y as f64]).collect();
    orient(&mut corners, board, |x, y| mean_gray(&gray, w, h, x, y));
    Ok(corners)
}

/// Grey levels (Rec. 601 luma) of an image, row by row.
pub(crate) fn gray(image: &RgbImage) -> Vec<u8> {
    image
        .data()
        .iter()
        .map(|p| ((p[0] as u32 * 299 + p[1] as u32 * 587 + p[2] as u32 * 114) / 1000) as u8)
        .collect()
}

/// Puts detected corners in the board frame's order: rows run along +x with the board's z
/// away from the camera (the printed face is seen), and the origin is the end whose outer
/// square is black.
fn orient(corners: &mut [[f64; 2]], board: &Board, gray_at: impl Fn(f64, f64) -> f64) {
    let (cols, n) = (board.cols, corners.len());
    let step = |c: &[[f64; 2]], a: usize, b: usize| [c[b][0] - c[a][0], c[b][1] - c[a][1]];
    let (dx, dy) = (step(corners, 0, 1), step(corners, 0, cols));
    // image x right, y down: the board's x × y points into the image when its face is seen
    if dx[0] * dy[1] - dx[1] * dy[0] < 0.0 {
        for row in corners.chunks_mut(cols) {
            row.reverse();
        }
    }
    let outer = |at: usize, along: usize, across: usize| {
        let (a, b) = (step(corners, along, at), step(corners, across, at));
        let c = corners[at];
        gray_at(c[0] + 0.5 * (a[0] + b[0]), c[1] + 0.5 * (a[1] + b[1]))
    };
    let first = outer(0, 1, cols);
    let last = outer(n - 1, n - 2, n - 1 - cols);
    if first > last {
        corners.reverse();
    }
}

/// Mean grey of the 3×3 pixels around (x, y), clamped to the image.
fn mean_gray(gray: &[u8], w: usize, h: usize, x: f64, y: f64) -> f64 {
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    let mut sum = 0.0;
    for dy in -1..=1 {
        for dx in -1..=1 {
            let px = (cx + dx).clamp(0, w as i64 - 1) as usize;
            let py = (cy + dy).clamp(0, h as i64 - 1) as usize;
            sum += gray[py * w + px] as f64;
        }
    }
    sum / 9.0
}
