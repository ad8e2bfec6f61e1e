//! Orientation extractor `gabor`: a bank of N Gabor kernels (OpenCV's `getGaborKernel`
//! convention), per-pixel orientation of the largest |response| in [0, π) (as Chai et al.
//! 2012 pick it), and a confidence.
//!
//! Speed comes from two facts (see `bank` and `fft2`): the responses to all N kernels are
//! linear combinations of a few angular-harmonic basis responses (a Gabor kernel is smooth in
//! θ), and those basis responses are computed with FFTs over the hair mask's bounding box only,
//! cut into tiles of 128² FFTs (overlap-save; tiles without hair skipped), two kernels per
//! complex transform. The argmax over the N orientations then runs on mask pixels, tile by tile.
//!
//! Confidence, in [0, 1], is the response-weighted orientation coherence — one minus the
//! circular variance of the orientations θ_i weighted by (|R_i| − min |R|) — times the pixel's
//! response contrast (max |R| − min |R|) relative to the 90th percentile of the contrast over the
//! mask, capped at 1. Flat or isotropic texture scores near 0; a clean strand near 0.5–1.
//!
//! Optional refinement (as in the hair-modelling literature): the bank is run again on the
//! confidence map, and a pixel takes the new orientation where its confidence rises.

pub mod argmax;
pub mod bank;
pub mod fft2;
pub mod naive;
pub mod synthetic;

use argmax::{padded, Evaluator, PixelResult};
use bank::{decompose, BankParams, Decomposition, Kernel};
use fft2::{kernel_pair_spectrum, smooth_size, Fft2, Work};
use hairloop_api::options::{odd, within};
use hairloop_api::{
    Factory, Grid, Mask, OrientationExtractor, OrientationField, Plugin, PluginInfo, RgbImage,
    StageError, StageKind,
};
use rustfft::num_complex::Complex32;
use std::collections::HashMap;
use std::f32::consts::PI;
use std::sync::{Arc, Mutex};

// The defaults — sigma 1.8 across, 2.4 along (gamma 0.75) and a 4 px wavelength — are the
// filter of Paris et al. 2004, widely reused for hair orientation maps.
hairloop_api::options! {
    /// Options of orientation extractor `gabor`.
    pub struct GaborOptions {
        /// kernels over [0, π); the field is quantised to π/orientations
        orientations: usize = 32, within(2.0, 720.0);
        /// kernel side, px
        kernel_size: usize = 17, odd(3, 101);
        /// Gaussian sigma across the strand, px (OpenCV sigma)
        sigma: f64 = 1.8, within(0.1, 50.0);
        /// cosine wavelength, px (OpenCV lambd)
        lambda: f64 = 4.0, within(1.0, 200.0);
        /// aspect ratio; sigma along the strand = sigma / gamma (OpenCV gamma)
        gamma: f64 = 0.75, within(0.05, 20.0);
        /// refinement passes of the bank on the confidence map (0 = none)
        iterations: usize = 0, within(0.0, 20.0);
        /// Gaussian sigma, px, of a confidence-weighted averaging of the field over the mask, so weak-response pixels take their confident neighbours' orientation (0 = none)
        smoothing: f64 = 0.0, within(0.0, 50.0);
        /// kernel energy the angular-harmonic decomposition may drop; 0 = exact bank
        tolerance: f64 = 1e-6, within(0.0, 0.1);
        /// worker threads; 0 = all cores
        threads: usize = 0, within(0.0, 256.0);
    }
}

impl GaborOptions {
    pub fn bank_params(&self) -> BankParams {
        BankParams {
            orientations: self.orientations,
            kernel_size: self.kernel_size,
            sigma: self.sigma,
            lambda: self.lambda,
            gamma: self.gamma,
        }
    }
}

/// The per-pixel result of one pass of the bank over a gray image.
#[derive(Clone, Debug, PartialEq)]
pub struct BankResponse {
    /// Index of the kernel with the largest |response| (its wave direction is iπ/N); 0 off-mask.
    pub bin: Grid<u16>,
    /// Response-weighted orientation coherence in [0, 1]; 0 off-mask.
    pub coherence: Grid<f32>,
    /// max |R| − min |R| over the bank; 0 off-mask.
    pub contrast: Grid<f32>,
}

/// Transposed spectra of the basis kernel pairs for one FFT size.
type Spectra = Arc<Vec<Vec<Complex32>>>;

/// Which bank, tolerance and FFT size a set of kernel spectra belongs to (floats as bits).
type SpectraKey = (usize, usize, u64, u64, u64, u64, usize, usize);

/// Kernel spectra shared by every bank in the process, so repeated calls with the same
/// parameters and box size (every iteration of a run, or `gabor_field` from the CLI) skip
/// that work. A run alternates between a few sizes; a handful of entries is plenty.
fn spectra_cache() -> &'static Mutex<HashMap<SpectraKey, Spectra>> {
    static CACHE: std::sync::OnceLock<Mutex<HashMap<SpectraKey, Spectra>>> =
        std::sync::OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Entries kept in the spectra cache (each is a few tens of MB at 512×512).
const CACHED_SIZES: usize = 4;

/// A prepared bank: its decomposition (kernel spectra live in a process-wide cache).
pub struct GaborBank {
    options: GaborOptions,
    decomposition: Decomposition,
    /// The argmax over the N orientations from the decomposition's planes.
    evaluator: Evaluator,
}

impl std::fmt::Debug for GaborBank {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GaborBank")
            .field("options", &self.options)
            .field("filters", &self.decomposition.basis.len())
            .finish()
    }
}

impl GaborBank {
    pub fn new(options: GaborOptions) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&options)?;
        let decomposition = decompose(&options.bank_params(), options.tolerance);
        let evaluator = Evaluator::new(options.orientations, decomposition.harmonics);
        Ok(GaborBank {
            options,
            decomposition,
            evaluator,
        })
    }

    pub fn options(&self) -> &GaborOptions {
        &self.options
    }

    /// Number of images filtered per pass (2M + 1, or N when the bank is used directly).
    pub fn filters(&self) -> usize {
        self.decomposition.basis.len()
    }

    fn threads(&self) -> usize {
        hairloop_api::parallel::threads(self.options.threads)
    }

    /// The orientation field of an RGB image over `mask` (see the crate docs).
    pub fn field(&self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        if !rgb.same_size(mask) {
            return Err(StageError::input(format!(
                "orientation `gabor`: image is {}x{} but the mask is {}x{}",
                rgb.width(),
                rgb.height(),
                mask.width(),
                mask.height()
            )));
        }
        self.field_of_gray(&rgb.to_gray(), mask)
    }

    /// The orientation field of a gray image (any scale) over `mask`.
    pub fn field_of_gray(
        &self,
        gray: &Grid<f32>,
        mask: &Mask,
    ) -> Result<OrientationField, StageError> {
        if !gray.same_size(mask) {
            return Err(StageError::input(format!(
                "orientation `gabor`: image is {}x{} but the mask is {}x{}",
                gray.width(),
                gray.height(),
                mask.width(),
                mask.height()
            )));
        }
        if gray.data().iter().any(|v| !v.is_finite()) {
            return Err(StageError::input(
                "orientation `gabor`: the image has non-finite values",
            ));
        }
        let k = self.options.kernel_size;
        if gray.width() < k || gray.height() < k {
            // every response would be the border's reflection of a few pixels
            return Err(StageError::input(format!(
                "orientation `gabor`: the image is {}x{}, smaller than the {k}x{k} kernel",
                gray.width(),
                gray.height()
            )));
        }
        let n = self.options.orientations;
        let response = self.respond(gray, mask);
        let mut field = to_field(response, mask, n);
        for _ in 0..self.options.iterations {
            let again = self.respond(&field.confidence, mask);
            let refined = to_field(again, mask, n);
            for i in 0..mask.len() {
                if refined.confidence.data()[i] > field.confidence.data()[i] {
                    field.angle.data_mut()[i] = refined.angle.data()[i];
                    field.confidence.data_mut()[i] = refined.confidence.data()[i];
                }
            }
        }
        Ok(field.smoothed(mask, self.options.smoothing))
    }

    /// One pass of the bank: argmax kernel, coherence and contrast at every mask pixel.
    pub fn respond(&self, gray: &Grid<f32>, mask: &Mask) -> BankResponse {
        self.respond_in_tiles(gray, mask, tile_fft_side(self.options.kernel_size / 2))
    }

    /// [`GaborBank::respond`] over the mask's bounding box cut into tiles, each filtered by
    /// FFTs of at most `side` × `side` (overlap-save: a tile's window is the tile and `r` px
    /// around it, so its inner part is exact). A tile's buffers stay in the cache and no buffer
    /// grows with the frame, which is what a cold process pays for (fresh pages); tiles without
    /// mask pixels are skipped.
    fn respond_in_tiles(&self, gray: &Grid<f32>, mask: &Mask, side: usize) -> BankResponse {
        let (w, h) = (gray.width(), gray.height());
        let mut out = BankResponse {
            bin: Grid::new(w, h, 0),
            coherence: Grid::new(w, h, 0.0),
            contrast: Grid::new(w, h, 0.0),
        };
        let Some((x0, y0, x1, y1)) = mask.bounding_box() else {
            return out;
        };
        let r = self.options.kernel_size / 2;
        let fft_side = |extent: usize| smooth_size((extent + 2 * r).min(side));
        let (fw, fh) = (fft_side(x1 - x0), fft_side(y1 - y0));
        let (tw, th) = (fw - 2 * r, fh - 2 * r);
        let tiles: Vec<(usize, usize, usize, usize)> = (y0..y1)
            .step_by(th)
            .flat_map(|ty| (x0..x1).step_by(tw).map(move |tx| (tx, ty)))
            .map(|(tx, ty)| (tx, ty, tw.min(x1 - tx), th.min(y1 - ty)))
            .filter(|&(tx, ty, cols, rows)| {
                (ty..ty + rows).any(|y| mask.data()[y * w + tx..y * w + tx + cols].contains(&true))
            })
            .collect();
        let fft = Fft2::new(fw, fh);
        let kernels = self.kernel_spectra(&fft);
        let filters = self.decomposition.basis.len();
        let evaluator = &self.evaluator;
        let scale = 1.0 / (fw * fh) as f32;
        let results = hairloop_api::parallel::map_with(
            &tiles,
            self.threads(),
            || TileWork::new(fw * fh, filters, tw * th, padded(tw)),
            |work, &(tx, ty, cols, rows)| {
                // the tile's window, with OpenCV's default border (reflect-101) off the image
                let columns: Vec<usize> = (0..fw)
                    .map(|wx| reflect101(tx as i64 - r as i64 + wx as i64, w))
                    .collect();
                for (wy, row) in work.window.chunks_exact_mut(fw).enumerate() {
                    let sy = reflect101(ty as i64 - r as i64 + wy as i64, h);
                    let src = &gray.data()[sy * w..(sy + 1) * w];
                    for (v, &sx) in row.iter_mut().zip(&columns) {
                        *v = Complex32::new(src[sx], 0.0);
                    }
                }
                fft.forward(&mut work.window, &mut work.spectrum, &mut work.fft);
                // pair p fills planes 2p and 2p + 1 (tile rows of `cols`, `tw` apart)
                for (pair, kernel) in kernels.iter().enumerate() {
                    for ((p, a), b) in work.product.iter_mut().zip(&work.spectrum).zip(kernel) {
                        *p = a * b;
                    }
                    fft.inverse(&mut work.product, &mut work.filtered, &mut work.fft);
                    let plane = tw * th;
                    let (re, im) = work.planes[2 * pair * plane..].split_at_mut(plane);
                    for y in 0..rows {
                        let row = &work.filtered[(y + r) * fw + r..][..cols];
                        for (x, v) in row.iter().enumerate() {
                            re[y * tw + x] = v.re * scale;
                            if 2 * pair + 1 < filters {
                                im[y * tw + x] = v.im * scale;
                            }
                        }
                    }
                }
                // the argmax over each row's mask span
                let mut found = vec![PixelResult::default(); cols * rows];
                let stride = padded(tw);
                for y in 0..rows {
                    let mrow = &mask.data()[(ty + y) * w + tx..][..cols];
                    let (Some(first), Some(last)) =
                        (mrow.iter().position(|&m| m), mrow.iter().rposition(|&m| m))
                    else {
                        continue;
                    };
                    let len = last + 1 - first;
                    for j in 0..filters {
                        let src = &work.planes[j * tw * th + y * tw + first..][..len];
                        work.segment[j * stride..j * stride + len].copy_from_slice(src);
                    }
                    let dst = &mut found[y * cols + first..][..len];
                    evaluator.run(&work.segment, stride, len, dst);
                }
                found
            },
        );
        for (&(tx, ty, cols, rows), found) in tiles.iter().zip(results) {
            for (y, found) in found.chunks_exact(cols).take(rows).enumerate() {
                let at = (ty + y) * w + tx;
                let inside = &mask.data()[at..at + cols];
                let bin = &mut out.bin.data_mut()[at..at + cols];
                let coherence = &mut out.coherence.data_mut()[at..at + cols];
                let contrast = &mut out.contrast.data_mut()[at..at + cols];
                for x in (0..cols).filter(|&x| inside[x]) {
                    bin[x] = found[x].bin;
                    coherence[x] = found[x].coherence;
                    contrast[x] = found[x].contrast;
                }
            }
        }
        out
    }

    /// Kernel spectra for this FFT size, from the cache or computed (in parallel).
    fn kernel_spectra(&self, fft: &Fft2) -> Spectra {
        let o = &self.options;
        let key = (
            o.orientations,
            o.kernel_size,
            o.sigma.to_bits(),
            o.lambda.to_bits(),
            o.gamma.to_bits(),
            o.tolerance.to_bits(),
            fft.width,
            fft.height,
        );
        if let Some(s) = spectra_cache()
            .lock()
            .map(|m| m.get(&key).cloned())
            .ok()
            .flatten()
        {
            return s;
        }
        let pairs: Vec<&[Kernel]> = self.decomposition.basis.chunks(2).collect();
        let spectra = Arc::new(hairloop_api::parallel::map_with(
            &pairs,
            self.threads(),
            Work::default,
            |work, pair| kernel_pair_spectrum(fft, &pair[0], pair.get(1), work),
        ));
        if let Ok(mut cache) = spectra_cache().lock() {
            if cache.len() >= CACHED_SIZES {
                cache.clear();
            }
            cache.insert(key, Arc::clone(&spectra));
        }
        spectra
    }
}

/// The FFT side of a tile for kernels of radius `r`: 128 (the tile's 112 × 112 inner part, with
/// its buffers, stays in a core's cache) unless the kernel is so large that the overlap would
/// dominate; then four kernel widths.
fn tile_fft_side(r: usize) -> usize {
    smooth_size((8 * r).max(128))
}

/// One worker's buffers for a tile.
struct TileWork {
    window: Vec<Complex32>,
    spectrum: Vec<Complex32>,
    product: Vec<Complex32>,
    filtered: Vec<Complex32>,
    fft: Work,
    /// the basis responses over the tile, plane by plane
    planes: Vec<f32>,
    /// one row's mask span of every plane, side by side, as the evaluator reads them
    segment: Vec<f32>,
}

impl TileWork {
    fn new(points: usize, filters: usize, tile: usize, stride: usize) -> Self {
        let zero = Complex32::new(0.0, 0.0);
        TileWork {
            window: vec![zero; points],
            spectrum: vec![zero; points],
            product: vec![zero; points],
            filtered: vec![zero; points],
            fft: Work::default(),
            // an odd count of filters leaves the last pair's imaginary plane unused
            planes: vec![0.0; (filters + 1) * tile],
            segment: vec![0.0; filters * stride],
        }
    }
}

/// Strand orientation from a bank response: the strand runs across the kernel's wave
/// direction, so θ = bin·π/N + π/2 (mod π). Confidence as in the crate docs.
fn to_field(response: BankResponse, mask: &Mask, orientations: usize) -> OrientationField {
    let BankResponse {
        bin,
        coherence,
        contrast,
    } = response;
    let mut contrasts: Vec<f32> = mask
        .data()
        .iter()
        .zip(contrast.data())
        .filter(|(m, _)| **m)
        .map(|(_, c)| *c)
        .collect();
    let reference = if contrasts.is_empty() {
        0.0
    } else {
        let k = (contrasts.len() - 1) * 9 / 10;
        *contrasts.select_nth_unstable_by(k, |a, b| a.total_cmp(b)).1
    };
    // the response's planes become the field's, in place: their pages are touched already
    // (fresh ones cost a cold process more than the arithmetic), and both are 0 off the mask
    // as a field's are
    let (mut angle, mut confidence) = (contrast, coherence);
    // kernel i's wave direction is iπ/N; the strands run across it
    let angle_of_bin: Vec<f32> = (0..orientations)
        .map(|i| {
            hairloop_api::orientation::wrap(i as f32 * PI / orientations as f32 + PI / 2.0, PI)
        })
        .collect();
    let pixels = angle
        .data_mut()
        .iter_mut()
        .zip(confidence.data_mut())
        .zip(bin.data().iter().zip(mask.data()));
    for ((angle, confidence), (&bin, &inside)) in pixels {
        if !inside {
            continue;
        }
        let strength = if reference > 0.0 {
            (*angle / reference).min(1.0)
        } else {
            0.0
        };
        *confidence *= strength;
        *angle = angle_of_bin[usize::from(bin)];
    }
    OrientationField {
        angle,
        confidence,
        directed: false,
    }
}

/// OpenCV's BORDER_REFLECT_101: …, 2, 1 | 0, 1, 2, …, n−1 | n−2, …
pub fn reflect101(i: i64, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let period = 2 * (n as i64 - 1);
    let m = i.rem_euclid(period);
    (if m < n as i64 { m } else { period - m }) as usize
}

/// The Gabor orientation field of `rgb` over `mask` (the CLI's entry point).
pub fn gabor_field(
    rgb: &RgbImage,
    mask: &Mask,
    params: &GaborOptions,
) -> Result<OrientationField, StageError> {
    GaborBank::new(params.clone())?.field(rgb, mask)
}

/// The extractor a run builds: one prepared bank reused every iteration.
#[derive(Debug)]
pub struct GaborExtractor {
    bank: GaborBank,
}

impl GaborExtractor {
    pub fn new(options: GaborOptions) -> Result<Self, StageError> {
        Ok(GaborExtractor {
            bank: GaborBank::new(options)?,
        })
    }
}

impl OrientationExtractor for GaborExtractor {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        self.bank.field(rgb, mask)
    }
}

/// The plugins of this crate: orientation extractor `gabor`.
pub fn plugins() -> Vec<Plugin> {
    vec![Plugin::new(
        PluginInfo::new(
            "gabor",
            StageKind::Orientation,
            "Gabor filter bank: argmax orientation in [0, π) and a confidence",
            env!("CARGO_PKG_VERSION"),
        ),
        Factory::Orientation,
        |o: GaborOptions, _| Ok(Box::new(GaborExtractor::new(o)?) as Box<dyn OrientationExtractor>),
    )]
}

#[cfg(test)]
mod tests;
