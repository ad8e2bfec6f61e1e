//! The chessboard: its corners in its own frame, and a renderer of it as a pinhole camera
//! sees it (synthetic views for the tests and for the emulator's calibration scene).
//!
//! The board frame: origin at the first inner corner, x along a row of `cols` corners, y
//! along a column of `rows`, z = x × y (into the board when its printed face is seen). The
//! square diagonally outward from the origin is black; the square outward from the last
//! corner is white (the counts differ in parity), which is how a detection's 180° ambiguity
//! is resolved.

use hairloop_api::{Grid, Intrinsics, Pose, RgbImage, Vec3};
use serde::{Deserialize, Serialize};

/// A chessboard of `cols` × `rows` inner corners, squares `square_m` wide.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Board {
    pub cols: usize,
    pub rows: usize,
    pub square_m: f64,
}

/// Grey levels of the synthetic views.
const BLACK: f64 = 25.0;
const WHITE: f64 = 225.0;
const BACKGROUND: f64 = 110.0;

/// The most corners (or squares) a side of a board may have: OpenCV's detectors take far fewer,
/// and a larger count is a typing error, not a board.
pub const MAX_SIDE: usize = 100;

impl Board {
    /// A board whose detections are unambiguous: at least 3 × 3 inner corners, counts of
    /// different parity (so one end's outer square is black and the other's white), a square
    /// between 1 mm and 1 m.
    pub fn new(cols: usize, rows: usize, square_m: f64) -> Result<Board, String> {
        if cols < 3 || rows < 3 {
            return Err(format!(
                "a {cols}×{rows} board is too small: at least 3×3 inner corners"
            ));
        }
        if cols > MAX_SIDE || rows > MAX_SIDE {
            return Err(format!(
                "a {cols}×{rows} board is no printed board: at most {MAX_SIDE} inner corners a side"
            ));
        }
        if (cols + rows).is_multiple_of(2) {
            return Err(format!(
                "a {cols}×{rows} board reads the same turned half a turn, so its pose is \
                 ambiguous: use inner-corner counts of different parity (e.g. 9×6)"
            ));
        }
        if !(0.001..=1.0).contains(&square_m) {
            return Err(format!(
                "square size {square_m} m is not between 1 mm and 1 m"
            ));
        }
        Ok(Board {
            cols,
            rows,
            square_m,
        })
    }

    /// Parses `COLSxROWS` (inner corners) and a square size in millimetres.
    pub fn parse(size: &str, square_mm: f64) -> Result<Board, String> {
        let (c, r) = size
            .split_once(['x', 'X', '×'])
            .ok_or_else(|| format!("board `{size}`: expected COLSxROWS inner corners, e.g. 9x6"))?;
        let count = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| format!("board `{size}`: `{s}` is not a count of inner corners"))
        };
        Board::new(count(c)?, count(r)?, square_mm / 1000.0)
    }

    pub fn corner_count(&self) -> usize {
        self.cols * self.rows
    }

    /// The inner corners in the board frame, row by row (the order detections are given in).
    pub fn corners(&self) -> Vec<Vec3> {
        (0..self.rows)
            .flat_map(|r| {
                (0..self.cols).map(move |c| {
                    Vec3::new(c as f64 * self.square_m, r as f64 * self.square_m, 0.0)
                })
            })
            .collect()
    }

    /// The board's centre in its own frame.
    pub fn centre(&self) -> Vec3 {
        Vec3::new(
            (self.cols - 1) as f64 * self.square_m / 2.0,
            (self.rows - 1) as f64 * self.square_m / 2.0,
            0.0,
        )
    }

    /// Grey level of the printed board at board-frame point (x, y): the squares, then a white
    /// margin one square wide; `None` off the sheet.
    fn shade(&self, x: f64, y: f64) -> Option<f64> {
        let s = self.square_m;
        let (i, j) = ((x / s).floor() + 1.0, (y / s).floor() + 1.0);
        let in_squares = |k: f64, n: usize| k >= 0.0 && k <= n as f64;
        if in_squares(i, self.cols) && in_squares(j, self.rows) {
            let black = (i as i64 + j as i64) % 2 == 0;
            return Some(if black { BLACK } else { WHITE });
        }
        let in_sheet = |v: f64, n: usize| v >= -2.0 * s && v <= (n as f64 + 1.0) * s;
        (in_sheet(x, self.cols) && in_sheet(y, self.rows)).then_some(WHITE)
    }

    /// The board as a camera with `intrinsics` sees it at `board_in_camera` (p_camera = T ·
    /// p_board). Returns the image and the depth (metres along the optical axis, 0 off it).
    pub fn render(&self, board_in_camera: &Pose, intrinsics: &Intrinsics) -> (RgbImage, Grid<f32>) {
        render_sheet(|x, y| self.shade(x, y), board_in_camera, intrinsics)
    }
}

/// A flat sheet whose grey level at board-frame point (x, y) is `shade` (`None` off it) as a
/// camera with `intrinsics` sees it at `board_in_camera`: each pixel the mean of 4×4 rays, so
/// corners land with sub-pixel accuracy. The image and the depth (0 where the sheet does not
/// cover the whole pixel).
pub(crate) fn render_sheet(
    shade: impl Fn(f64, f64) -> Option<f64>,
    board_in_camera: &Pose,
    intrinsics: &Intrinsics,
) -> (RgbImage, Grid<f32>) {
    const N: usize = 4;
    let rot = board_in_camera.rotation.to_rotation_matrix();
    let normal = rot * Vec3::z();
    let origin = board_in_camera.translation.vector;
    let inverse = board_in_camera.inverse();
    let (w, h) = (intrinsics.width, intrinsics.height);
    let mut depth = Grid::new(w, h, 0.0f32);
    let mut rgb = Grid::new(w, h, [0u8; 3]);
    for y in 0..h {
        for x in 0..w {
            let mut sum = 0.0;
            let mut z_sum = 0.0;
            let mut hits = 0;
            for sy in 0..N {
                for sx in 0..N {
                    let u = x as f64 + (sx as f64 + 0.5) / N as f64 - 0.5;
                    let v = y as f64 + (sy as f64 + 0.5) / N as f64 - 0.5;
                    let ray = Vec3::new(
                        (u - intrinsics.cx) / intrinsics.fx,
                        (v - intrinsics.cy) / intrinsics.fy,
                        1.0,
                    );
                    let along = normal.dot(&ray);
                    let seen = (along.abs() > 1e-9)
                        .then(|| normal.dot(&origin) / along)
                        .filter(|t| *t > 0.0)
                        .and_then(|t| {
                            let p = inverse * nalgebra::Point3::from(ray * t);
                            shade(p.x, p.y).map(|g| (g, t))
                        });
                    sum += match seen {
                        Some((g, t)) => {
                            z_sum += t;
                            hits += 1;
                            g
                        }
                        None => BACKGROUND,
                    };
                }
            }
            let g = (sum / (N * N) as f64).round().clamp(0.0, 255.0) as u8;
            *rgb.get_mut(x, y).expect("in the image") = [g, g, g];
            if hits == N * N {
                *depth.get_mut(x, y).expect("in the image") = (z_sum / hits as f64) as f32;
            }
        }
    }
    (rgb, depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boards_that_read_the_same_turned_are_refused() {
        assert!(Board::new(8, 6, 0.02).unwrap_err().contains("parity"));
        assert!(Board::new(2, 5, 0.02).unwrap_err().contains("too small"));
        assert!(Board::parse("9x6", 25.0).is_ok());
        assert!(Board::parse("nine", 25.0)
            .unwrap_err()
            .contains("COLSxROWS"));
        assert!(Board::parse("9x6", 0.0)
            .unwrap_err()
            .contains("square size"));
    }

    #[test]
    fn the_origin_corner_has_a_black_outer_square_and_the_last_a_white_one() {
        let b = Board::new(9, 6, 0.02).unwrap();
        let s = b.square_m;
        assert_eq!(b.shade(-s / 2.0, -s / 2.0), Some(BLACK));
        let (x, y) = (8.5 * s, 5.5 * s);
        assert_eq!(b.shade(x, y), Some(WHITE));
        assert_eq!(b.shade(-1.5 * s, 0.0), Some(WHITE), "the margin is white");
        assert_eq!(b.shade(-3.0 * s, 0.0), None);
        assert_eq!(b.corners()[b.cols], Vec3::new(0.0, s, 0.0), "row by row");
    }
}
