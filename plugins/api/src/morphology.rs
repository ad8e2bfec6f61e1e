//! Binary morphology with square structuring elements and connected components (beside
//! [`Mask::erode`]), for every stage that cleans up a mask.

use crate::Mask;

/// Dilation with a `size × size` square: the complement's erosion, with the border counted as
/// outside the complement so regions can grow up to the frame edge.
pub fn dilate(mask: &Mask, size: usize) -> Mask {
    if size <= 1 {
        return mask.clone();
    }
    // Pad by the radius so the erosion of the complement sees "not hair" beyond the border.
    let r = size / 2;
    let (w, h) = (mask.width(), mask.height());
    let padded = Mask::from_fn(w + 2 * r, h + 2 * r, |x, y| {
        let inside = x >= r && y >= r && x < w + r && y < h + r;
        !(inside && mask[(x - r, y - r)])
    });
    let eroded = padded.erode(size);
    Mask::from_fn(w, h, |x, y| !eroded[(x + r, y + r)])
}

/// Opening (erosion then dilation): removes specks smaller than the square.
pub fn open(mask: &Mask, size: usize) -> Mask {
    if size <= 1 {
        return mask.clone();
    }
    dilate(&mask.erode(size), size)
}

/// Closing (dilation then erosion): fills gaps narrower than the square. The erosion is done on
/// a padded frame so hair touching the frame edge is not eaten away by the border.
pub fn close(mask: &Mask, size: usize) -> Mask {
    if size <= 1 {
        return mask.clone();
    }
    let r = size / 2;
    let (w, h) = (mask.width(), mask.height());
    let grown = dilate(mask, size);
    // Replicate the edge so the border does not count as background for this erosion.
    let padded = Mask::from_fn(w + 2 * r, h + 2 * r, |x, y| {
        let sx = x.saturating_sub(r).min(w - 1);
        let sy = y.saturating_sub(r).min(h - 1);
        grown[(sx, sy)]
    });
    let eroded = padded.erode(size);
    Mask::from_fn(w, h, |x, y| eroded[(x + r, y + r)])
}

/// Only the largest 8-connected region of `mask` (ties: the one met first in row order).
pub fn keep_largest_component(mask: &Mask) -> Mask {
    let (w, h) = (mask.width(), mask.height());
    let mut label = vec![0u32; w * h];
    let mut sizes = vec![0usize]; // label 0 = background
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !mask.data()[start] || label[start] != 0 {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        label[start] = id;
        stack.push(start);
        while let Some(i) = stack.pop() {
            size += 1;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if mask.data()[j] && label[j] == 0 {
                        label[j] = id;
                        stack.push(j);
                    }
                }
            }
        }
        sizes.push(size);
    }
    let best = (1..sizes.len()).max_by_key(|&i| (sizes[i], std::cmp::Reverse(i)));
    match best {
        None => mask.clone(),
        Some(best) => {
            Mask::from_vec(w, h, label.iter().map(|&l| l == best as u32).collect()).unwrap()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_dilate(mask: &Mask, size: usize) -> Mask {
        let r = (size / 2) as i64;
        Mask::from_fn(mask.width(), mask.height(), |x, y| {
            (-r..=r).any(|dy| {
                (-r..=r).any(|dx| {
                    mask.get_signed(x as i64 + dx, y as i64 + dy)
                        .copied()
                        .unwrap_or(false)
                })
            })
        })
    }

    #[test]
    fn dilation_matches_brute_force() {
        let mut s = 7u64;
        let mask = Mask::from_fn(23, 17, |_, _| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 40).is_multiple_of(9)
        });
        for size in [1, 3, 5, 7] {
            assert_eq!(
                dilate(&mask, size),
                brute_dilate(&mask, size),
                "size {size}"
            );
        }
    }

    #[test]
    fn opening_removes_specks_and_closing_fills_gaps() {
        let mut mask = Mask::from_fn(30, 30, |x, y| (5..25).contains(&x) && (5..25).contains(&y));
        mask[(1, 1)] = true; // a speck
        mask[(15, 15)] = false; // a hole
        let opened = open(&mask, 3);
        assert!(!opened[(1, 1)]);
        assert!(opened[(10, 10)]);
        let closed = close(&mask, 3);
        assert!(closed[(15, 15)]);
        assert!(!closed[(27, 27)]);
        // a block touching the frame edge survives closing
        let edge = Mask::from_fn(10, 10, |x, _| x < 4);
        assert_eq!(close(&edge, 5), edge);
    }

    #[test]
    fn largest_component_is_kept() {
        let mask = Mask::from_fn(20, 10, |x, y| (x < 3 && y < 3) || (x > 8 && y > 2));
        let kept = keep_largest_component(&mask);
        assert!(!kept[(0, 0)]);
        assert!(kept[(15, 5)]);
        assert_eq!(kept.count(), 11 * 7);
    }
}
