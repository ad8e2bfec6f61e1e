//! The per-iteration picture: difference heat map, regions, current strands, target strands
//! considered, the chosen cluster and the final strokes, drawn over the camera image.

use crate::Plan;
use hairloop_api::orientation::max_distance;
use hairloop_api::{DifferenceMap, Grid, RgbImage, Vec2};

const REGION_EDGE: [u8; 3] = [255, 230, 0];
const CURRENT: [u8; 3] = [0, 220, 255];
const CONSIDERED: [u8; 3] = [170, 170, 170];
const CLUSTER: [u8; 3] = [40, 230, 40];
const STROKE: [u8; 3] = [255, 0, 200];
const ROOT: [u8; 3] = [255, 255, 255];

/// The overlay picture, the size of `rgb`. Difference pixels outside `rgb` are left out, so
/// mismatched sizes draw what overlaps rather than fail.
pub fn draw_overlay(rgb: &RgbImage, plan: &Plan, difference: &DifferenceMap) -> RgbImage {
    let mut img = heat_map(rgb, difference);
    draw_region_edges(&mut img, plan, difference);
    for s in plan.selections.iter() {
        for t in &s.considered {
            polyline(&mut img, &t.points, 0.0, CONSIDERED);
        }
    }
    for s in plan.selections.iter() {
        for t in &s.cluster {
            polyline(&mut img, &t.points, 0.0, CLUSTER);
        }
    }
    for c in &plan.candidates {
        polyline(&mut img, &c.strand.points, 0.0, CURRENT);
        if let Some(r) = c.strand.root() {
            disc(&mut img, r, 1.5, ROOT);
        }
    }
    for s in &plan.strokes {
        polyline(&mut img, &s.path, 1.0, STROKE);
        if let Some(&start) = s.path.first() {
            disc(&mut img, start, 3.0, STROKE);
        }
        if let Some(root) = s.origin.root {
            disc(&mut img, root, 2.5, ROOT);
        }
    }
    img
}

/// The image dimmed, with the difference blended in where it counts (blue = none, red = max).
fn heat_map(rgb: &RgbImage, difference: &DifferenceMap) -> RgbImage {
    let max = max_distance(difference.directed) as f64;
    Grid::from_fn(rgb.width(), rgb.height(), |x, y| {
        let p = rgb[(x, y)];
        let d = difference
            .values
            .get_signed(x as i64, y as i64)
            .copied()
            .filter(|v| v.is_finite());
        match d {
            Some(v) => {
                let c = heat_colour((v as f64 / max).clamp(0.0, 1.0));
                std::array::from_fn(|k| ((p[k] as f64 * 0.4) + (c[k] as f64 * 0.6)) as u8)
            }
            None => p.map(|v| (v as f64 * 0.6) as u8),
        }
    })
}

/// Blue → cyan → yellow → red.
fn heat_colour(t: f64) -> [u8; 3] {
    let stops = [
        [0.0, 0.0, 255.0],
        [0.0, 255.0, 255.0],
        [255.0, 255.0, 0.0],
        [255.0, 0.0, 0.0],
    ];
    let s = t * (stops.len() - 1) as f64;
    let i = (s.floor() as usize).min(stops.len() - 2);
    let f = s - i as f64;
    std::array::from_fn(|k| (stops[i][k] * (1.0 - f) + stops[i + 1][k] * f).round() as u8)
}

fn draw_region_edges(img: &mut RgbImage, plan: &Plan, difference: &DifferenceMap) {
    let (w, h) = (difference.values.width(), difference.values.height());
    let mut member = Grid::new(w, h, false);
    for r in &plan.regions {
        for &i in &r.pixels {
            if i < member.len() {
                member.data_mut()[i] = true;
            }
        }
    }
    for y in 0..h {
        for x in 0..w {
            if !member[(x, y)] {
                continue;
            }
            let edge = [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
                .iter()
                .any(|(dx, dy)| {
                    !member
                        .get_signed(x as i64 + dx, y as i64 + dy)
                        .copied()
                        .unwrap_or(false)
                });
            if edge {
                put(img, x as i64, y as i64, REGION_EDGE);
            }
        }
    }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as usize) < img.width() && (y as usize) < img.height() {
        img[(x as usize, y as usize)] = c;
    }
}

fn disc(img: &mut RgbImage, p: Vec2, radius: f64, c: [u8; 3]) {
    if !(p.x.is_finite() && p.y.is_finite()) {
        return;
    }
    let r = radius.ceil() as i64;
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= radius * radius + 0.25 {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

/// Consecutive points joined; `half_width` 0 draws a one-pixel line.
fn polyline(img: &mut RgbImage, points: &[Vec2], half_width: f64, c: [u8; 3]) {
    for w in points.windows(2) {
        let d = w[1] - w[0];
        let steps = (d.norm() * 2.0).ceil().clamp(1.0, 1e5) as usize;
        for k in 0..=steps {
            let p = w[0] + d * (k as f64 / steps as f64);
            if half_width > 0.0 {
                disc(img, p, half_width, c);
            } else if p.x.is_finite() && p.y.is_finite() {
                put(img, p.x.round() as i64, p.y.round() as i64, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{Selection, Strand, Stroke, StrokeOrigin};

    #[test]
    fn overlay_draws_heat_strokes_and_tolerates_size_mismatch() {
        let rgb = Grid::new(40, 30, [100u8, 100, 100]);
        let difference = DifferenceMap {
            values: Grid::from_fn(40, 30, |x, _| if x < 20 { 0.0 } else { f32::NAN }),
            score: 0.0,
            directed: false,
            mismatched: 0,
        };
        let plan = Plan {
            selections: vec![Selection {
                considered: vec![Strand::new(vec![
                    Vec2::new(30.0, 2.0),
                    Vec2::new(30.0, 28.0),
                ])],
                ..Selection::default()
            }],
            strokes: vec![Stroke {
                path: vec![
                    Vec2::new(2.0, 15.0),
                    Vec2::new(38.0, 15.0),
                    Vec2::new(500.0, 15.0),
                ],
                origin: StrokeOrigin {
                    root: Some(Vec2::new(10.0, 15.0)),
                    ..StrokeOrigin::default()
                },
            }],
            ..Plan::default()
        };
        let img = draw_overlay(&rgb, &plan, &difference);
        assert_eq!((img.width(), img.height()), (40, 30));
        // zero difference blends blue in; no difference dims
        assert_eq!(img[(5, 5)], [40, 40, 193]);
        assert_eq!(img[(35, 5)], [60, 60, 60]);
        assert_eq!(img[(30, 5)], CONSIDERED);
        assert_eq!(img[(25, 15)], STROKE);
        assert_eq!(img[(10, 15)], ROOT);
        // a difference map larger than the image is clipped, not a panic
        let big = DifferenceMap {
            values: Grid::new(80, 80, 1.0),
            ..difference
        };
        assert_eq!(draw_overlay(&rgb, &plan, &big).width(), 40);
    }
}
