//! GrabCut refinement of a threshold mask (OpenCV), built with the `grabcut` feature.
//!
//! Seeds: deep inside the mask (eroded) is sure hair, far outside (beyond a dilation) is sure
//! background, the band between is "probably" whatever the thresholds said.

use hairloop_api::morphology::dilate;
use hairloop_api::{Mask, RgbImage, StageError};
use opencv::core::{Mat, Rect, Vec3b};
use opencv::imgproc::{grab_cut, GC_BGD, GC_FGD, GC_INIT_WITH_MASK, GC_PR_BGD, GC_PR_FGD};
use opencv::prelude::*;

fn cv(e: opencv::Error) -> StageError {
    StageError::runtime(format!("segmenter `color`: OpenCV GrabCut failed: {e}"))
}

/// The GrabCut segmentation seeded by `mask`, run for `iterations`.
pub fn refine(rgb: &RgbImage, mask: &Mask, iterations: usize) -> Result<Mask, StageError> {
    let (w, h) = (rgb.width() as i32, rgb.height() as i32);
    let band = ((w.min(h) / 40).max(2) * 2 + 1) as usize;
    let sure_fg = mask.erode(band);
    let maybe = dilate(mask, band);
    let seeds: Vec<u8> = (0..mask.len())
        .map(|i| {
            if sure_fg.data()[i] {
                GC_FGD as u8
            } else if mask.data()[i] {
                GC_PR_FGD as u8
            } else if maybe.data()[i] {
                GC_PR_BGD as u8
            } else {
                GC_BGD as u8
            }
        })
        .collect();
    // OpenCV wants BGR
    let bgr: Vec<u8> = rgb.data().iter().flat_map(|p| [p[2], p[1], p[0]]).collect();
    let image = Mat::new_rows_cols_with_bytes::<Vec3b>(h, w, &bgr).map_err(cv)?;
    let mut labels = Mat::new_rows_cols_with_data(h, w, &seeds)
        .map_err(cv)?
        .try_clone()
        .map_err(cv)?;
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
    .map_err(cv)?;
    let out = labels.data_bytes().map_err(cv)?;
    let refined = Mask::from_vec(
        w as usize,
        h as usize,
        out.iter()
            .map(|&l| l as i32 == GC_FGD || l as i32 == GC_PR_FGD)
            .collect(),
    )
    .ok_or_else(|| StageError::runtime("segmenter `color`: GrabCut returned a wrong-size mask"))?;
    Ok(refined)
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
        let refined = refine(&rgb, &seed, 4).unwrap();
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
