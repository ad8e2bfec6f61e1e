//! Row-major 2D grids: images, depth maps, masks and per-pixel fields.

use crate::Similarity;

/// A row-major 2D array of `T`, `width × height`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

/// 8-bit RGB image.
pub type RgbImage = Grid<[u8; 3]>;
/// Depth in metres along the camera's z axis; `0.0` (or a non-finite value) means no reading.
pub type DepthMap = Grid<f32>;
/// A binary mask; `true` = inside (e.g. hair).
pub type Mask = Grid<bool>;

impl<T> std::ops::Index<(usize, usize)> for Grid<T> {
    type Output = T;
    /// The cell at (x, y); panics outside the grid.
    #[inline]
    fn index(&self, (x, y): (usize, usize)) -> &T {
        assert!(
            x < self.width && y < self.height,
            "({x}, {y}) is outside the {}×{} grid",
            self.width,
            self.height
        );
        &self.data[y * self.width + x]
    }
}

impl<T> std::ops::IndexMut<(usize, usize)> for Grid<T> {
    #[inline]
    fn index_mut(&mut self, (x, y): (usize, usize)) -> &mut T {
        assert!(
            x < self.width && y < self.height,
            "({x}, {y}) is outside the {}×{} grid",
            self.width,
            self.height
        );
        &mut self.data[y * self.width + x]
    }
}

impl<T: Clone> Grid<T> {
    /// A grid filled with `value`.
    pub fn new(width: usize, height: usize, value: T) -> Self {
        Grid {
            width,
            height,
            data: vec![value; width * height],
        }
    }
}

impl<T> Grid<T> {
    /// Wraps row-major data; `None` when its length is not `width × height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Option<Self> {
        (data.len() == width * height).then_some(Grid {
            width,
            height,
            data,
        })
    }

    /// A grid whose cell (x, y) is `f(x, y)`.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> T) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                data.push(f(x, y));
            }
        }
        Grid {
            width,
            height,
            data,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn len(&self) -> usize {
        self.data.len()
    }
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
    pub fn same_size<U>(&self, other: &Grid<U>) -> bool {
        self.width == other.width && self.height == other.height
    }
    pub fn data(&self) -> &[T] {
        &self.data
    }
    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
    /// The cell at (x, y), `None` outside the grid (as `slice::get`); `grid[(x, y)]` is the
    /// access that panics there.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Option<&T> {
        (x < self.width && y < self.height).then(|| &self.data[y * self.width + x])
    }
    #[inline]
    pub fn get_mut(&mut self, x: usize, y: usize) -> Option<&mut T> {
        (x < self.width && y < self.height).then(|| &mut self.data[y * self.width + x])
    }
    /// [`get`](Self::get) with signed coordinates, for neighbours that may lie off the grid.
    #[inline]
    pub fn get_signed(&self, x: i64, y: i64) -> Option<&T> {
        let (x, y) = (usize::try_from(x).ok()?, usize::try_from(y).ok()?);
        self.get(x, y)
    }
    /// The cell nearest to a sub-pixel position, `None` outside the grid.
    #[inline]
    pub fn at(&self, p: crate::Vec2) -> Option<&T> {
        self.get_signed(p.x.round() as i64, p.y.round() as i64)
    }
    pub fn map<U>(&self, f: impl FnMut(&T) -> U) -> Grid<U> {
        Grid {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(f).collect(),
        }
    }
    pub fn rows(&self) -> std::slice::ChunksExact<'_, T> {
        self.data.chunks_exact(self.width.max(1))
    }
}

impl Grid<f32> {
    /// Bilinear sample at a sub-pixel position; `None` outside the grid.
    pub fn bilinear(&self, x: f64, y: f64) -> Option<f32> {
        let (x0, y0, fx, fy) = self.corner(x, y)?;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let a = self[(x0, y0)] as f64;
        let b = self[(x1, y0)] as f64;
        let c = self[(x0, y1)] as f64;
        let d = self[(x1, y1)] as f64;
        Some(
            (a * (1.0 - fx) * (1.0 - fy) + b * fx * (1.0 - fy) + c * (1.0 - fx) * fy + d * fx * fy)
                as f32,
        )
    }
}

impl<T> Grid<T> {
    /// Top-left integer corner and fractions for bilinear sampling.
    fn corner(&self, x: f64, y: f64) -> Option<(usize, usize, f64, f64)> {
        if self.width == 0
            || self.height == 0
            || !(x > -0.5
                && y > -0.5
                && x < self.width as f64 - 0.5
                && y < self.height as f64 - 0.5)
        {
            return None;
        }
        let x = x.clamp(0.0, (self.width - 1) as f64);
        let y = y.clamp(0.0, (self.height - 1) as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        Some((x0, y0, x - x0 as f64, y - y0 as f64))
    }
}

impl RgbImage {
    /// Bilinear sample of an RGB image; `None` outside.
    pub fn bilinear_rgb(&self, x: f64, y: f64) -> Option<[u8; 3]> {
        let (x0, y0, fx, fy) = self.corner(x, y)?;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let (a, b, c, d) = (
            &self[(x0, y0)],
            &self[(x1, y0)],
            &self[(x0, y1)],
            &self[(x1, y1)],
        );
        let mut out = [0u8; 3];
        for k in 0..3 {
            let v = a[k] as f64 * (1.0 - fx) * (1.0 - fy)
                + b[k] as f64 * fx * (1.0 - fy)
                + c[k] as f64 * (1.0 - fx) * fy
                + d[k] as f64 * fx * fy;
            out[k] = v.round().clamp(0.0, 255.0) as u8;
        }
        Some(out)
    }

    /// Luma in [0, 1] (Rec. 601 weights).
    pub fn to_gray(&self) -> Grid<f32> {
        self.map(|p| (0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32) / 255.0)
    }
}

impl<T: Clone> Grid<T> {
    /// Resamples `self` into a `width × height` grid through `to_dst`, the transform taking a
    /// position in `self` to the destination: each destination cell takes `sample` at the
    /// inverse-mapped position, or `outside` where that falls off the source.
    pub fn warp(
        &self,
        to_dst: &Similarity,
        width: usize,
        height: usize,
        outside: T,
        mut sample: impl FnMut(&Self, f64, f64) -> Option<T>,
    ) -> Grid<T> {
        let inv = to_dst.inverse();
        Grid::from_fn(width, height, |x, y| {
            let p = inv.transform_point(&nalgebra::Point2::new(x as f64, y as f64));
            sample(self, p.x, p.y).unwrap_or_else(|| outside.clone())
        })
    }
}

impl Mask {
    /// Number of `true` cells.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }

    /// Bounding box [x0, x1) × [y0, y1) of the `true` cells, `None` when there are none.
    pub fn bounding_box(&self) -> Option<(usize, usize, usize, usize)> {
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for (y, row) in self.rows().enumerate() {
            if let (Some(a), Some(b)) = (row.iter().position(|&m| m), row.iter().rposition(|&m| m))
            {
                x0 = x0.min(a);
                x1 = x1.max(b + 1);
                y0 = y0.min(y);
                y1 = y + 1;
            }
        }
        (x0 != usize::MAX).then_some((x0, y0, x1, y1))
    }

    /// Morphological erosion with a `size × size` square structuring element (paper eq. 2).
    /// Cells beyond the border count as outside, so hair touching the frame edge erodes too.
    /// Separable: a 1D minimum along rows, then along columns, each O(n) per line.
    pub fn erode(&self, size: usize) -> Mask {
        if size <= 1 || self.is_empty() {
            return self.clone();
        }
        let r = size / 2;
        let (w, h) = (self.width, self.height);
        let mut rows = Mask::new(w, h, false);
        for y in 0..h {
            let line: Vec<bool> = (0..w).map(|x| self[(x, y)]).collect();
            for (x, v) in erode_line(&line, r).into_iter().enumerate() {
                rows[(x, y)] = v;
            }
        }
        let mut out = Mask::new(w, h, false);
        for x in 0..w {
            let line: Vec<bool> = (0..h).map(|y| rows[(x, y)]).collect();
            for (y, v) in erode_line(&line, r).into_iter().enumerate() {
                out[(x, y)] = v;
            }
        }
        out
    }
}

/// `out[i]` is true when every `line[j]`, |i − j| ≤ r, exists and is true.
fn erode_line(line: &[bool], r: usize) -> Vec<bool> {
    // Run length of trues ending at i (from the left) and starting at i (from the right).
    let n = line.len();
    let mut left = vec![0usize; n];
    let mut right = vec![0usize; n];
    for i in 0..n {
        left[i] = if line[i] {
            1 + if i > 0 { left[i - 1] } else { 0 }
        } else {
            0
        };
    }
    for i in (0..n).rev() {
        right[i] = if line[i] {
            1 + if i + 1 < n { right[i + 1] } else { 0 }
        } else {
            0
        };
    }
    (0..n)
        .map(|i| line[i] && left[i] > r && right[i] > r && i >= r && i + r < n)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erosion_matches_brute_force() {
        let mut state = 12345u64;
        let mask = Grid::from_fn(40, 30, |_, _| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            !(state >> 33).is_multiple_of(5)
        });
        for size in [1usize, 3, 5, 15] {
            let r = (size / 2) as i64;
            let fast = mask.erode(size);
            for y in 0..30i64 {
                for x in 0..40i64 {
                    let mut all = true;
                    for dy in -r..=r {
                        for dx in -r..=r {
                            all &= mask.get_signed(x + dx, y + dy).copied().unwrap_or(false);
                        }
                    }
                    assert_eq!(
                        fast[(x as usize, y as usize)],
                        all,
                        "size {size} at ({x},{y})"
                    );
                }
            }
        }
    }

    #[test]
    fn bilinear_interpolates_and_refuses_outside() {
        let g = Grid::from_vec(2, 2, vec![0.0f32, 1.0, 2.0, 3.0]).unwrap();
        assert_eq!(g.bilinear(0.5, 0.5), Some(1.5));
        assert_eq!(g.bilinear(1.0, 0.0), Some(1.0));
        assert_eq!(g.bilinear(-1.0, 0.0), None);
    }

    #[test]
    fn warp_by_translation_moves_content() {
        let g = Grid::from_fn(8, 8, |x, y| (x == 2 && y == 3) as u8 as f32);
        let t = Similarity::new(nalgebra::Vector2::new(3.0, 1.0), 0.0, 1.0);
        let w = g.warp(&t, 8, 8, 0.0, |g, x, y| g.bilinear(x, y));
        assert_eq!(w[(5, 4)], 1.0);
        assert_eq!(w[(2, 3)], 0.0);
    }
}
