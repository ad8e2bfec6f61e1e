//! Pictures of perception results.

use hairloop_api::orientation::max_distance;
use hairloop_api::{DifferenceMap, RgbImage};

/// A blue (similar) → red (different) colour for t in [0, 1].
pub fn heat_colour(t: f32) -> [u8; 3] {
    let t = t.clamp(0.0, 1.0);
    // blue → cyan → yellow → red
    let (r, g, b) = if t < 1.0 / 3.0 {
        let u = t * 3.0;
        (0.0, u, 1.0)
    } else if t < 2.0 / 3.0 {
        let u = t * 3.0 - 1.0;
        (u, 1.0, 1.0 - u)
    } else {
        let u = t * 3.0 - 2.0;
        (1.0, 1.0 - u, 0.0)
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

/// The difference map over a dimmed grey copy of the image (paper Fig. 5 style): pixels that
/// count are coloured by their difference (0 → blue, the maximum distance → red).
pub fn heatmap(image: &RgbImage, difference: &DifferenceMap) -> RgbImage {
    let max = max_distance(difference.directed);
    let grey = image.to_gray();
    RgbImage::from_fn(image.width(), image.height(), |x, y| {
        let g = (grey[(x, y)] * 255.0 * 0.6) as u8;
        let d = difference.values[(x, y)];
        if d.is_finite() {
            let c = heat_colour(d / max);
            let mix = |a: u8, b: u8| ((a as f32) * 0.3 + (b as f32) * 0.7) as u8;
            [mix(g, c[0]), mix(g, c[1]), mix(g, c[2])]
        } else {
            [g, g, g]
        }
    })
}

/// 5×7 glyphs (one row per byte, bit 4 = leftmost column) for the labels drawn on pictures.
fn glyph(c: char) -> Option<[u8; 7]> {
    Some(match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        'r' => [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10],
        'a' => [0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F],
        'd' => [0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F],
        'n' => [0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11],
        'o' => [0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E],
        't' => [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06],
        's' => [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E],
        'c' => [0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E],
        'e' => [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E],
        ' ' => [0; 7],
        _ => return None,
    })
}

/// Draws `text` with its top-left corner at (x, y), each glyph pixel a `scale`² block, on a
/// dark box so it reads over any picture. Characters without a glyph are skipped.
pub fn draw_text(
    img: &mut RgbImage,
    x: usize,
    y: usize,
    text: &str,
    scale: usize,
    colour: [u8; 3],
) {
    let scale = scale.max(1);
    let glyphs: Vec<[u8; 7]> = text.chars().filter_map(glyph).collect();
    let (w, h) = (glyphs.len() * 6 * scale + scale, 9 * scale);
    for yy in y..(y + h).min(img.height()) {
        for xx in x..(x + w).min(img.width()) {
            let p = &mut img[(xx, yy)];
            *p = [p[0] / 4, p[1] / 4, p[2] / 4];
        }
    }
    for (i, g) in glyphs.iter().enumerate() {
        for (row, bits) in g.iter().enumerate() {
            for col in 0..5 {
                if bits & (0x10 >> col) == 0 {
                    continue;
                }
                let (px, py) = (x + scale + (i * 6 + col) * scale, y + scale + row * scale);
                for dy in 0..scale {
                    for dx in 0..scale {
                        if px + dx < img.width() && py + dy < img.height() {
                            img[(px + dx, py + dy)] = colour;
                        }
                    }
                }
            }
        }
    }
}

/// The heat-map with its score written in red in the top-left corner (paper Fig. 5 panels).
pub fn scored_heatmap(image: &RgbImage, difference: &DifferenceMap) -> RgbImage {
    let mut out = heatmap(image, difference);
    let scale = (image.width() / 170).max(1);
    draw_text(
        &mut out,
        4,
        4,
        &format!("{:.4} rad", difference.score),
        scale,
        [255, 40, 40],
    );
    out
}

/// The image, marked as not scored (a panel whose target leaves too few pixels to score).
pub fn not_scored(image: &RgbImage) -> RgbImage {
    let mut out = image.clone();
    let scale = (image.width() / 170).max(1);
    draw_text(&mut out, 4, 4, "not scored", scale, [255, 40, 40]);
    out
}

/// A colour-wheel picture of an orientation field: hue = angle (over π for undirected fields,
/// 2π for directed), brightness = confidence.
pub fn orientation_picture(field: &hairloop_api::OrientationField) -> RgbImage {
    let period = if field.directed {
        std::f32::consts::TAU
    } else {
        std::f32::consts::PI
    };
    // the hue wheel with full saturation, each channel a clamped tent of the sextant h in
    // [0, 6): no match on the sextant per pixel
    let pixels = field
        .angle
        .data()
        .iter()
        .zip(field.confidence.data())
        .map(|(&angle, &confidence)| {
            let h = hairloop_api::orientation::wrap(angle, period) / period * 6.0;
            let v = confidence.clamp(0.0, 1.0) * 255.0;
            let channel = |c: f32| (c.clamp(0.0, 1.0) * v) as u8;
            [
                channel((h - 3.0).abs() - 1.0),
                channel(2.0 - (h - 2.0).abs()),
                channel(2.0 - (h - 4.0).abs()),
            ]
        })
        .collect();
    RgbImage::from_vec(field.width(), field.height(), pixels).expect("one pixel per field pixel")
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{Grid, MismatchRule, OrientationField};

    /// The wheel's six primaries and secondaries at their angles, for both periods; brightness
    /// follows confidence; an angle a period off wraps; between them, the hue's piecewise-linear
    /// channels (within one step of rounding).
    #[test]
    fn orientation_picture_is_the_hue_wheel() {
        use std::f32::consts::{PI, TAU};
        let corners = [
            [255, 0, 0],
            [255, 255, 0],
            [0, 255, 0],
            [0, 255, 255],
            [0, 0, 255],
            [255, 0, 255],
        ];
        for (directed, period) in [(false, PI), (true, TAU)] {
            let n = 600;
            let angle = |i: usize| i as f32 / n as f32 * period;
            let mut field = OrientationField {
                angle: Grid::from_fn(n, 3, |x, _| angle(x)),
                confidence: Grid::from_fn(n, 3, |_, y| [1.0, 0.5, 1.0][y]),
                directed,
            };
            for x in 0..n {
                field.angle[(x, 2)] = angle(x) - period; // one turn off
            }
            let picture = orientation_picture(&field);
            for (k, corner) in corners.iter().enumerate() {
                let x = k * n / 6;
                for (got, want) in picture[(x, 0)].iter().zip(corner) {
                    assert!(got.abs_diff(*want) <= 1, "{x}: {:?}", picture[(x, 0)]);
                }
                let half = picture[(x, 1)];
                for (got, want) in half.iter().zip(corner) {
                    assert!(
                        got.abs_diff(want / 2) <= 1,
                        "{x} at half confidence: {half:?}"
                    );
                }
            }
            for x in 0..n {
                let h = x as f32 / n as f32 * 6.0;
                let f = h - h.floor();
                let (r, g, b) = match h as u32 {
                    0 => (1.0, f, 0.0),
                    1 => (1.0 - f, 1.0, 0.0),
                    2 => (0.0, 1.0, f),
                    3 => (0.0, 1.0 - f, 1.0),
                    4 => (f, 0.0, 1.0),
                    _ => (1.0, 0.0, 1.0 - f),
                };
                let want = [r, g, b].map(|c: f32| (c * 255.0) as u8);
                for y in [0, 2] {
                    for (got, want) in picture[(x, y)].iter().zip(want) {
                        assert!(got.abs_diff(want) <= 1, "({x}, {y}): {:?}", picture[(x, y)]);
                    }
                }
            }
        }
    }

    #[test]
    fn heatmap_colours_by_difference_and_writes_the_score() {
        let img = Grid::new(200, 60, [128u8, 128, 128]);
        let mask = Grid::from_fn(200, 60, |x, _| x >= 100);
        let a = OrientationField {
            angle: Grid::new(200, 60, 0.0),
            confidence: Grid::new(200, 60, 1.0),
            directed: false,
        };
        let b = OrientationField {
            angle: Grid::from_fn(200, 60, |x, _| if x < 150 { 0.0 } else { 1.5 }),
            ..a.clone()
        };
        let d = DifferenceMap::compute(&a, &mask, &b, &Grid::new(200, 60, true), MismatchRule::Max);
        let out = scored_heatmap(&img, &d);
        let p_same = &out[(120, 50)];
        let p_diff = &out[(190, 50)];
        assert!(p_same[2] > p_same[0], "similar is blue: {p_same:?}");
        assert!(p_diff[0] > p_diff[2], "different is red: {p_diff:?}");
        assert_eq!(&out[(50, 50)], &[76, 76, 76], "outside the mask stays grey");
        // the label is drawn: some pure label-red pixels in the corner
        let red = (0..40)
            .flat_map(|y| (0..120).map(move |x| (x, y)))
            .filter(|&(x, y)| out[(x, y)] == [255, 40, 40])
            .count();
        assert!(red > 20);
    }
}
