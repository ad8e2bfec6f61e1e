//! GrabCut (OpenCV imgproc) from a seed label per pixel: what segmenter `face-grabcut` runs
//! from seeds around the face box, and segmenter `color` from seeds around its threshold mask.

use hairloop_api::morphology::dilate;
use hairloop_api::{Mask, RgbImage, StageError};
use opencv::core::{Mat, Rect, Vec3b};
use opencv::imgproc::grab_cut;
pub use opencv::imgproc::{GC_BGD, GC_FGD, GC_INIT_WITH_MASK, GC_PR_BGD, GC_PR_FGD};
use opencv::prelude::*;

/// The hair GrabCut finds from `seeds` (one `GC_*` label per pixel of `rgb`) in `iterations`;
/// errors are `stage`'s ("segmenter `color`").
pub fn run(
    rgb: &RgbImage,
    seeds: Vec<u8>,
    iterations: usize,
    stage: &str,
) -> Result<Mask, StageError> {
    let fail = |what: &'static str| {
        move |e: opencv::Error| {
            StageError::runtime(format!("{stage}: OpenCV GrabCut failed to {what}: {e}"))
        }
    };
    let (w, h) = (rgb.width() as i32, rgb.height() as i32);
    // OpenCV wants BGR
    let bgr: Vec<u8> = rgb.data().iter().flat_map(|p| [p[2], p[1], p[0]]).collect();
    let image =
        Mat::new_rows_cols_with_bytes::<Vec3b>(h, w, &bgr).map_err(fail("wrap an image"))?;
    let mut labels = Mat::new_rows_cols_with_data(h, w, &seeds)
        .map_err(fail("wrap the seeds"))?
        .try_clone()
        .map_err(fail("copy the seeds"))?;
    let (mut bgd, mut fgd) = (Mat::default(), Mat::default());
    grab_cut(
        &image,
        &mut labels,
        Rect::default(),
        &mut bgd,
        &mut fgd,
        iterations as i32,
        GC_INIT_WITH_MASK,
    )
    .map_err(fail("run"))?;
    let out = labels.data_bytes().map_err(fail("read its labels"))?;
    Mask::from_vec(
        w as usize,
        h as usize,
        out.iter()
            .map(|&l| l as i32 == GC_FGD || l as i32 == GC_PR_FGD)
            .collect(),
    )
    .ok_or_else(|| StageError::runtime(format!("{stage}: GrabCut returned a wrong-size mask")))
}

/// Seeds around a rough mask: deep inside it (eroded) sure hair, far outside (beyond a
/// dilation) sure background, the band between "probably" whatever the mask says.
pub fn seeds_around(mask: &Mask) -> Vec<u8> {
    let band = (mask.width().min(mask.height()) / 40).max(2) * 2 + 1;
    let sure_fg = mask.erode(band);
    let maybe = dilate(mask, band);
    (0..mask.len())
        .map(|i| {
            let label = if sure_fg.data()[i] {
                GC_FGD
            } else if mask.data()[i] {
                GC_PR_FGD
            } else if maybe.data()[i] {
                GC_PR_BGD
            } else {
                GC_BGD
            };
            label as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::Grid;

    #[test]
    fn grabcut_repairs_a_sloppy_seed() {
        // a dark disc on a light background; the seed mask is the disc shifted by 4 px
        let inside = |x: usize, y: usize, cx: f64| {
            let (dx, dy) = (x as f64 - cx, y as f64 - 40.0);
            dx * dx + dy * dy < 20.0 * 20.0
        };
        let rgb = Grid::from_fn(80, 80, |x, y| {
            if inside(x, y, 40.0) {
                [50 + (x % 5) as u8 * 4, 35, 25]
            } else {
                [220, 215, 205 + (y % 3) as u8 * 5]
            }
        });
        let truth = Mask::from_fn(80, 80, |x, y| inside(x, y, 40.0));
        let seed = Mask::from_fn(80, 80, |x, y| inside(x, y, 44.0));
        let refined = run(&rgb, seeds_around(&seed), 4, "test").unwrap();
        let wrong = |m: &Mask| {
            m.data()
                .iter()
                .zip(truth.data())
                .filter(|(a, b)| a != b)
                .count()
        };
        assert!(
            wrong(&refined) < wrong(&seed) / 2,
            "{} vs {}",
            wrong(&refined),
            wrong(&seed)
        );
    }
}
