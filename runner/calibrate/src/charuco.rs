//! ChArUco boards (OpenCV's `aruco`): a chessboard with an ArUco marker in each white square,
//! so every corner found is known by its marker's id — a view need not show the whole board,
//! and its pose is never ambiguous. The board frame and the corners' positions in it are
//! OpenCV's own (`CharucoBoard::chessboardCorners`).

use crate::board::render_sheet;
use crate::cv;
use crate::Detection;
use hairloop_api::{Grid, Intrinsics, Pose, RgbImage, Vec3};
use opencv::aruco::{CharucoBoard, CharucoBoardTrait, CharucoBoardTraitConst, Dictionary};
use opencv::core::{Mat, Point2f, Ptr, Size, Vector};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

/// Fewest corners a view must show to be used (a pose from fewer is fragile).
pub const MIN_CORNERS: usize = 6;

/// The dictionaries a board may be printed from: OpenCV's predefined ones.
const DICTIONARIES: [&str; 16] = [
    "4x4_50", "4x4_100", "4x4_250", "4x4_1000", "5x5_50", "5x5_100", "5x5_250", "5x5_1000",
    "6x6_50", "6x6_100", "6x6_250", "6x6_1000", "7x7_50", "7x7_100", "7x7_250", "7x7_1000",
];

/// A ChArUco board: `squares_x` × `squares_y` squares of `square_m`, markers of `marker_m`
/// from `dictionary` (e.g. "4x4_50", OpenCV's DICT_4X4_50).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Charuco {
    pub squares_x: usize,
    pub squares_y: usize,
    pub square_m: f64,
    pub marker_m: f64,
    pub dictionary: String,
}

impl Charuco {
    pub fn new(
        squares_x: usize,
        squares_y: usize,
        square_m: f64,
        marker_m: f64,
        dictionary: &str,
    ) -> Result<Charuco, String> {
        if squares_x < 3 || squares_y < 3 {
            return Err(format!(
                "a {squares_x}×{squares_y} ChArUco board is too small: at least 3×3 squares"
            ));
        }
        let most = crate::board::MAX_SIDE;
        if squares_x > most || squares_y > most {
            return Err(format!(
                "a {squares_x}×{squares_y} ChArUco board is no printed board: at most {most} \
                 squares a side"
            ));
        }
        if !(0.001..=1.0).contains(&square_m) {
            return Err(format!(
                "square size {square_m} m is not between 1 mm and 1 m"
            ));
        }
        if !(marker_m > 0.0 && marker_m < square_m) {
            return Err(format!(
                "the marker ({} mm) must be smaller than the square ({} mm)",
                marker_m * 1000.0,
                square_m * 1000.0
            ));
        }
        let dictionary = dictionary.to_lowercase();
        let Some(index) = DICTIONARIES.iter().position(|d| *d == dictionary) else {
            return Err(format!(
                "unknown ArUco dictionary `{dictionary}`: one of {}",
                DICTIONARIES.join(", ")
            ));
        };
        let markers = (squares_x * squares_y) / 2;
        let size: usize = dictionary[dictionary.find('_').expect("listed") + 1..]
            .parse()
            .expect("listed");
        if markers > size {
            return Err(format!(
                "a {squares_x}×{squares_y} board needs {markers} markers, more than dictionary \
                 {} holds ({size})",
                DICTIONARIES[index]
            ));
        }
        Ok(Charuco {
            squares_x,
            squares_y,
            square_m,
            marker_m,
            dictionary,
        })
    }

    /// Parses `SQUARESxSQUARES` and the square and marker sizes in millimetres.
    pub fn parse(
        size: &str,
        square_mm: f64,
        marker_mm: f64,
        dictionary: &str,
    ) -> Result<Charuco, String> {
        let (x, y) = size
            .split_once(['x', 'X', '×'])
            .ok_or_else(|| format!("ChArUco board `{size}`: expected SQUARESxSQUARES, e.g. 7x5"))?;
        let count = |s: &str| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| format!("ChArUco board `{size}`: `{s}` is not a count of squares"))
        };
        Charuco::new(
            count(x)?,
            count(y)?,
            square_mm / 1000.0,
            marker_mm / 1000.0,
            dictionary,
        )
    }

    fn dictionary(&self) -> Result<Ptr<Dictionary>, String> {
        let index = DICTIONARIES
            .iter()
            .position(|d| *d == self.dictionary)
            .ok_or("unknown dictionary")?;
        opencv::aruco::get_predefined_dictionary_i32(index as i32)
            .map_err(cv("load the ArUco dictionary"))
    }

    fn board(&self) -> Result<Ptr<CharucoBoard>, String> {
        self.board_of(&self.dictionary()?)
    }

    /// The board on a dictionary already loaded.
    fn board_of(&self, dictionary: &Ptr<Dictionary>) -> Result<Ptr<CharucoBoard>, String> {
        CharucoBoard::create(
            self.squares_x as i32,
            self.squares_y as i32,
            self.square_m as f32,
            self.marker_m as f32,
            dictionary,
        )
        .map_err(cv("make the ChArUco board"))
    }

    /// Every inner corner in the board frame, by id.
    pub fn corners(&self) -> Result<Vec<Vec3>, String> {
        Ok(self
            .board()?
            .chessboard_corners()
            .iter()
            .map(|p| Vec3::new(p.x as f64, p.y as f64, p.z as f64))
            .collect())
    }

    /// The corners a view shows, with their board-frame positions.
    pub fn detect(&self, image: &RgbImage) -> Result<Detection, String> {
        let (w, h) = (image.width(), image.height());
        let gray: Vec<u8> = crate::detect::gray(image);
        let mat =
            Mat::new_rows_cols_with_data(h as i32, w as i32, &gray).map_err(cv("wrap an image"))?;
        let dictionary = self.dictionary()?;
        let mut marker_corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        opencv::aruco::detect_markers_def(&mat, &dictionary, &mut marker_corners, &mut ids)
            .map_err(cv("look for ArUco markers"))?;
        let none = || {
            format!(
                "no ChArUco corners of a {}×{} board ({} markers) found: is the board in view, \
                 sharp and evenly lit, and are its size and dictionary right?",
                self.squares_x, self.squares_y, self.dictionary
            )
        };
        if ids.is_empty() {
            return Err(none());
        }
        let board = self.board_of(&dictionary)?;
        let (mut corners, mut corner_ids) = (Mat::default(), Mat::default());
        opencv::aruco::interpolate_corners_charuco_def(
            &marker_corners,
            &ids,
            &mat,
            &board,
            &mut corners,
            &mut corner_ids,
        )
        .map_err(cv("find the ChArUco corners"))?;
        let n = corner_ids.total();
        if n == 0 {
            return Err(none());
        }
        if n < MIN_CORNERS {
            return Err(format!(
                "only {n} ChArUco corner(s) found (at least {MIN_CORNERS} are needed): show more \
                 of the board"
            ));
        }
        // the corners interpolated from the markers came half a pixel off on rendered views
        // (both axes, every corner); refining them on the image puts them where the squares
        // meet, to a tenth of a pixel — in a window that stays inside the white margin
        // between a corner and the nearest marker (a marker's edge in it pulls the corner)
        let mut refined: Vector<Point2f> = (0..n as i32)
            .map(|k| corners.at::<Point2f>(k).copied())
            .collect::<Result<_, _>>()
            .map_err(cv("read a corner"))?;
        let criteria = opencv::core::TermCriteria::new(3, 50, 1e-4).map_err(cv("set a rule"))?;
        let window = self.refinement_half_window(&marker_corners);
        opencv::imgproc::corner_sub_pix(
            &mat,
            &mut refined,
            Size::new(window, window),
            Size::new(-1, -1),
            criteria,
        )
        .map_err(cv("refine the ChArUco corners"))?;
        let all = self.corners()?;
        let mut detection = Detection {
            image: Vec::with_capacity(n),
            object: Vec::with_capacity(n),
        };
        for k in 0..n as i32 {
            let id = *corner_ids.at::<i32>(k).map_err(cv("read a corner id"))? as usize;
            let p = refined.get(k as usize).map_err(cv("read a corner"))?;
            detection.image.push([p.x as f64, p.y as f64]);
            detection
                .object
                .push(*all.get(id).ok_or("a corner id beyond the board")?);
        }
        Ok(detection)
    }

    /// Half the side of the corner refinement's window, pixels: the margin between a square's
    /// corner and its marker, from the markers' mean side in the image; 2 to 8.
    fn refinement_half_window(&self, markers: &Vector<Vector<Point2f>>) -> i32 {
        let sides: Vec<f64> = markers
            .iter()
            .flat_map(|m| {
                let p: Vec<Point2f> = m.iter().collect();
                (0..p.len()).map(move |i| {
                    let (a, b) = (p[i], p[(i + 1) % p.len()]);
                    (((a.x - b.x).powi(2) + (a.y - b.y).powi(2)) as f64).sqrt()
                })
            })
            .collect();
        let side = sides.iter().sum::<f64>() / sides.len().max(1) as f64;
        let margin = side * (self.square_m / self.marker_m - 1.0) / 2.0;
        (margin.floor() as i32).clamp(2, 8)
    }

    /// The board as a camera with `intrinsics` sees it at `board_in_camera` (OpenCV's own
    /// drawing of it mapped onto its frame, a white margin of one square around it), for
    /// tests: the image and the depth.
    pub fn render(
        &self,
        board_in_camera: &Pose,
        intrinsics: &Intrinsics,
    ) -> Result<(RgbImage, Grid<f32>), String> {
        const PX_PER_SQUARE: usize = 100;
        let (wpx, hpx) = (
            self.squares_x * PX_PER_SQUARE,
            self.squares_y * PX_PER_SQUARE,
        );
        let mut drawn = Mat::default();
        self.board()?
            .draw(Size::new(wpx as i32, hpx as i32), &mut drawn, 0, 1)
            .map_err(cv("draw the board"))?;
        let bytes = drawn.data_bytes().map_err(cv("read the drawing"))?.to_vec();
        let per_m = PX_PER_SQUARE as f64 / self.square_m;
        let (wm, hm) = (
            self.squares_x as f64 * self.square_m,
            self.squares_y as f64 * self.square_m,
        );
        let s = self.square_m;
        let shade = |x: f64, y: f64| -> Option<f64> {
            if x >= 0.0 && y >= 0.0 && x < wm && y < hm {
                // bilinear between texel centres
                let (u, v) = (x * per_m - 0.5, y * per_m - 0.5);
                let (u0, v0) = (u.floor().max(0.0), v.floor().max(0.0));
                let (fu, fv) = ((u - u0).clamp(0.0, 1.0), (v - v0).clamp(0.0, 1.0));
                let at = |i: f64, j: f64| {
                    let (i, j) = ((i as usize).min(wpx - 1), (j as usize).min(hpx - 1));
                    bytes[j * wpx + i] as f64
                };
                let top = at(u0, v0) * (1.0 - fu) + at(u0 + 1.0, v0) * fu;
                let bottom = at(u0, v0 + 1.0) * (1.0 - fu) + at(u0 + 1.0, v0 + 1.0) * fu;
                return Some(top * (1.0 - fv) + bottom * fv);
            }
            (x >= -s && y >= -s && x < wm + s && y < hm + s).then_some(230.0)
        };
        Ok(render_sheet(shade, board_in_camera, intrinsics))
    }
}
