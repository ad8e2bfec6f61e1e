//! The report's figures (plotters): box plot of final differences (paper Fig. 4), convergence
//! curves with a ±1 standard deviation band (Fig. 3), the metric's validity per iteration, each
//! as PNG and SVG; and Fig. 5-style panel figures composed from the pictures the trials saved.

use super::load::{CurvePoint, Labelled, Run, Validity};
use crate::{image_io, stats};
use hairloop_api::RgbImage;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// File names (inside the plots folder) of what was drawn.
#[derive(Clone, Debug, Default)]
pub struct Figures {
    /// The folder they are in.
    pub dir: std::path::PathBuf,
    pub boxplot: Option<String>,
    pub convergence: Option<String>,
    /// (label, file) of each method's panel figure.
    pub panels: Vec<(String, String)>,
    /// The validity figure of each run with ground truth, by the run's position.
    pub validity: Vec<(usize, String)>,
}

const SIZE: (u32, u32) = (960, 540);
const FONT: &str = "sans-serif";

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
];

impl Figures {
    /// The validity figure of the run at `position`, if it has one.
    pub fn validity_of(&self, position: usize) -> Option<&str> {
        self.validity
            .iter()
            .find(|(i, _)| *i == position)
            .map(|(_, f)| f.as_str())
    }
}

fn colour(i: usize) -> RGBColor {
    COLOURS[i % COLOURS.len()]
}

/// Where a TrueType font for the plots' text is looked for (`HAIRLOOP_FONT` first).
const FONT_FILES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// plotters draws text with a font registered once per process.
fn ensure_font() -> Result<(), String> {
    static FONT_READY: OnceLock<Result<(), String>> = OnceLock::new();
    FONT_READY
        .get_or_init(|| {
            let candidates: Vec<String> = std::env::var("HAIRLOOP_FONT")
                .into_iter()
                .chain(FONT_FILES.iter().map(|s| s.to_string()))
                .collect();
            let (path, bytes) = candidates
                .iter()
                .find_map(|p| std::fs::read(p).ok().map(|b| (p.clone(), b)))
                .ok_or_else(|| {
                    format!(
                        "no font for the plots' text: install fonts-dejavu-core (scripts/setup.sh does) \
                         or set HAIRLOOP_FONT to a .ttf file (looked in {})",
                        candidates.join(", ")
                    )
                })?;
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font(FONT, FontStyle::Normal, bytes)
                .map_err(|_| format!("{path} is not a TrueType font plotters can read"))
        })
        .clone()
}

fn err(e: impl std::fmt::Display) -> String {
    format!("drawing: {e}")
}

/// Draws every figure into `dir`.
pub fn draw_all(runs: &[Run], methods: &[Labelled<'_>], dir: &Path) -> Result<Figures, String> {
    ensure_font()?;
    let mut figures = Figures {
        dir: dir.to_path_buf(),
        ..Figures::default()
    };
    let finals: Vec<(String, Vec<f64>)> = methods
        .iter()
        .map(|m| (m.label.clone(), m.method.finals.clone()))
        .filter(|(_, v)| !v.is_empty())
        .collect();
    if !finals.is_empty() {
        both_formats(
            dir,
            "boxplot",
            |a| boxplot(a, &finals),
            |a| boxplot(a, &finals),
        )?;
        figures.boxplot = Some("boxplot".into());
    }
    let curves: Vec<(String, &[CurvePoint])> = methods
        .iter()
        .map(|m| (m.label.clone(), m.method.curve.as_slice()))
        .filter(|(_, c)| !c.is_empty())
        .collect();
    if !curves.is_empty() {
        both_formats(
            dir,
            "convergence",
            |a| convergence(a, &curves),
            |a| convergence(a, &curves),
        )?;
        figures.convergence = Some("convergence".into());
    }
    for (i, run) in runs.iter().enumerate() {
        if run.validity.is_empty() {
            continue;
        }
        let name = format!("validity-{i:02}");
        let rows = &run.validity;
        both_formats(dir, &name, |a| validity(a, rows), |a| validity(a, rows))?;
        figures.validity.push((i, name));
    }
    for (i, m) in methods.iter().enumerate() {
        if m.method.panels.is_empty() {
            continue;
        }
        let img = panel_figure(m)?;
        let file = format!("panels-{i:02}-{}.png", file_safe(&m.label));
        image_io::write_rgb(&dir.join(&file), &img)?;
        figures.panels.push((m.label.clone(), file));
    }
    Ok(figures)
}

fn file_safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Draws one figure as `name.png` and `name.svg`.
fn both_formats(
    dir: &Path,
    name: &str,
    bitmap: impl Fn(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
    svg: impl Fn(DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), String> {
    both_formats_sized(dir, name, SIZE, bitmap, svg)
}

fn both_formats_sized(
    dir: &Path,
    name: &str,
    size: (u32, u32),
    bitmap: impl Fn(DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), String>,
    svg: impl Fn(DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), String>,
) -> Result<(), String> {
    let (w, h) = size;
    let mut buffer = vec![0u8; (w * h * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        bitmap(area.clone())?;
        area.present().map_err(err)?;
    }
    image_io::write_rgb(&dir.join(format!("{name}.png")), &to_image(buffer, w, h))?;
    let mut text = String::new();
    {
        let area = SVGBackend::with_string(&mut text, size).into_drawing_area();
        svg(area.clone())?;
        area.present().map_err(err)?;
    }
    let path = dir.join(format!("{name}.svg"));
    std::fs::write(&path, text).map_err(|e| format!("writing {}: {e}", path.display()))
}

fn to_image(buffer: Vec<u8>, w: u32, h: u32) -> RgbImage {
    let pixels = buffer.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    RgbImage::from_vec(w as usize, h as usize, pixels).expect("buffer matches its size")
}

/// A value range padded by 8 % on both sides (never empty).
fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(0.01);
    (lo - pad, hi + pad)
}

/// Paper Fig. 4: the distribution of final differences of each method — box from the first to
/// the third quartile, median line, Tukey whiskers to the furthest trial within 1.5 IQR —
/// with every trial as a dot.
fn boxplot<DB: DrawingBackend>(
    area: DrawingArea<DB, Shift>,
    data: &[(String, Vec<f64>)],
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let (lo, hi) = padded(data.iter().flat_map(|d| d.1.iter().copied()));
    let n = data.len() as f64;
    let mut chart = ChartBuilder::on(&area)
        .caption("Final orientation difference per method", (FONT, 26))
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5..n - 0.5, lo..hi)
        .map_err(err)?;
    let labels: Vec<String> = data.iter().map(|d| d.0.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(data.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            match labels.get(i as usize) {
                Some(l) if (x - i).abs() < 1e-6 && i >= 0.0 => l.clone(),
                _ => String::new(),
            }
        })
        .y_desc("final difference (rad)")
        .label_style((FONT, 20))
        .axis_desc_style((FONT, 20))
        .draw()
        .map_err(err)?;
    for (i, (_, values)) in data.iter().enumerate() {
        let (x, c) = (i as f64, colour(i));
        let (q1, median, q3) = (
            stats::quantile(values, 0.25),
            stats::median(values),
            stats::quantile(values, 0.75),
        );
        let fence = 1.5 * (q3 - q1);
        let inside = values
            .iter()
            .filter(|v| **v >= q1 - fence && **v <= q3 + fence);
        let low = inside.clone().fold(q1, |a, v| a.min(*v));
        let high = inside.fold(q3, |a, v| a.max(*v));
        let line = |points: Vec<(f64, f64)>| PathElement::new(points, c.stroke_width(2));
        chart
            .draw_series([
                Rectangle::new([(x - 0.18, q1), (x + 0.18, q3)], c.mix(0.12).filled()),
                Rectangle::new([(x - 0.18, q1), (x + 0.18, q3)], c.stroke_width(2)),
            ])
            .map_err(err)?;
        chart
            .draw_series([
                PathElement::new(
                    vec![(x - 0.18, median), (x + 0.18, median)],
                    c.stroke_width(4),
                ),
                line(vec![(x, q3), (x, high)]),
                line(vec![(x, q1), (x, low)]),
                line(vec![(x - 0.08, high), (x + 0.08, high)]),
                line(vec![(x - 0.08, low), (x + 0.08, low)]),
            ])
            .map_err(err)?;
        chart
            .draw_series(
                values
                    .iter()
                    .map(|v| Circle::new((x, *v), 4, c.mix(0.55).filled())),
            )
            .map_err(err)?;
    }
    Ok(())
}

/// The mesh of a chart over iterations 0..=`last`: at most one label per iteration, and only
/// at whole iterations (never "0 0 1 1 2").
fn iteration_mesh<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    last: u32,
    y_desc: &str,
) -> Result<(), String> {
    chart
        .configure_mesh()
        .x_desc("iteration")
        .x_labels((last as usize + 1).min(16))
        .x_label_formatter(&|x| {
            if (x - x.round()).abs() < 1e-9 {
                format!("{x:.0}")
            } else {
                String::new()
            }
        })
        .y_desc(y_desc)
        .label_style((FONT, 20))
        .axis_desc_style((FONT, 20))
        .draw()
        .map_err(err)
}

/// The metric's validity over iterations: perception fidelity, metric reach and sign agreement,
/// with the fidelity below which the report warns.
fn validity<DB: DrawingBackend>(
    area: DrawingArea<DB, Shift>,
    rows: &[Validity],
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let last = rows.iter().map(|v| v.iteration).max().unwrap_or(1).max(1);
    type Pick = fn(&Validity) -> Option<f64>;
    let series: [(&str, Pick); 3] = [
        ("perception fidelity ρ", |v| v.perception_fidelity),
        ("metric reach ρ", |v| v.metric_reach),
        ("sign agreement", |v| v.sign_agreement),
    ];
    let lowest = rows
        .iter()
        .flat_map(|v| series.iter().filter_map(|(_, f)| f(v)))
        .fold(0.0f64, f64::min);
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "How far the metric tracks the truth, per iteration",
            (FONT, 26),
        )
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..last as f64, lowest - 0.02..1.02)
        .map_err(err)?;
    iteration_mesh(&mut chart, last, "ρ, share")?;
    let warn = super::page::FIDELITY_WARNING;
    chart
        .draw_series(DashedLineSeries::new(
            [(0.0, warn), (last as f64, warn)],
            8,
            6,
            BLACK.mix(0.5).stroke_width(1),
        ))
        .map_err(err)?;
    for (i, (label, pick)) in series.iter().enumerate() {
        let c = colour(i);
        // a line through the iterations that have the value (no sign agreement at 0)
        let points: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|v| pick(v).map(|y| (v.iteration as f64, y)))
            .collect();
        chart
            .draw_series(LineSeries::new(points, c.stroke_width(3)))
            .map_err(err)?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .label_font((FONT, 20))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Paper Fig. 3: mean difference per iteration, with a band of ± one standard deviation.
fn convergence<DB: DrawingBackend>(
    area: DrawingArea<DB, Shift>,
    curves: &[(String, &[CurvePoint])],
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let last = curves
        .iter()
        .flat_map(|c| c.1.iter().map(|p| p.iteration))
        .max()
        .unwrap_or(1)
        .max(1);
    let (lo, hi) = padded(
        curves
            .iter()
            .flat_map(|c| c.1.iter().flat_map(|p| [p.mean - p.std, p.mean + p.std])),
    );
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Orientation difference over iterations (mean ± 1 s.d.)",
            (FONT, 26),
        )
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..last as f64, lo..hi)
        .map_err(err)?;
    iteration_mesh(&mut chart, last, "difference (rad)")?;
    for (i, (label, points)) in curves.iter().enumerate() {
        let c = colour(i);
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (p.iteration as f64, p.mean + p.std))
            .chain(
                points
                    .iter()
                    .rev()
                    .map(|p| (p.iteration as f64, p.mean - p.std)),
            )
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.iteration as f64, p.mean)),
                c.stroke_width(3),
            ))
            .map_err(err)?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 20))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Paper Fig. 5: a row per state (initial, final), a column per target, each panel the
/// difference heat-map over the state's image with its score.
fn panel_figure(m: &Labelled<'_>) -> Result<RgbImage, String> {
    let panels = &m.method.panels;
    let mut states: Vec<(&str, u32)> = Vec::new();
    let mut targets: Vec<&str> = Vec::new();
    for p in panels {
        if !states.iter().any(|s| s.0 == p.state) {
            states.push((&p.state, p.iteration));
        }
        if !targets.contains(&p.target.as_str()) {
            targets.push(&p.target);
        }
    }
    let pictures = panels
        .iter()
        .map(|p| {
            image_io::read_rgb(&m.method.panels_dir.join(&p.file)).map(|img| (p, half_size(&img)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (cw, ch) = pictures
        .iter()
        .map(|(_, i)| (i.width(), i.height()))
        .fold((1, 1), |a, b| (a.0.max(b.0), a.1.max(b.1)));
    let (left, top, gap) = (150usize, 64usize, 8usize);
    let (w, h) = (
        left + targets.len() * (cw + gap),
        top + states.len() * (ch + gap),
    );
    let mut canvas = RgbImage::new(w, h, [255, 255, 255]);
    let cell = |state: &str, target: &str| {
        let col = targets.iter().position(|t| *t == target).unwrap_or(0);
        let row = states.iter().position(|s| s.0 == state).unwrap_or(0);
        (left + col * (cw + gap), top + row * (ch + gap))
    };
    for (p, img) in &pictures {
        let (x0, y0) = cell(&p.state, &p.target);
        for y in 0..img.height() {
            for x in 0..img.width() {
                canvas[(x0 + x, y0 + y)] = img[(x, y)];
            }
        }
    }
    // Labels drawn with plotters onto the composed picture.
    let mut buffer: Vec<u8> = canvas.data().iter().flatten().copied().collect();
    {
        let area =
            BitMapBackend::with_buffer(&mut buffer, (w as u32, h as u32)).into_drawing_area();
        let text = |s: &str, x: usize, y: usize, size: u32| {
            area.draw(&Text::new(
                s.to_string(),
                (x as i32, y as i32),
                (FONT, size).into_font(),
            ))
            .map_err(err)
        };
        text(
            &format!("{}: trial 0 against every target", m.label),
            8,
            8,
            22,
        )?;
        for (i, t) in targets.iter().enumerate() {
            text(&format!("target {t}"), left + i * (cw + gap), 38, 18)?;
        }
        for (i, (state, iteration)) in states.iter().enumerate() {
            let y = top + i * (ch + gap) + ch / 2 - 20;
            text(state, 8, y, 20)?;
            text(&format!("iteration {iteration}"), 8, y + 24, 16)?;
        }
        area.present().map_err(err)?;
    }
    Ok(to_image(buffer, w as u32, h as u32))
}

/// Halves a picture (2×2 averages) so a figure of six panels stays a laptop screen wide.
fn half_size(img: &RgbImage) -> RgbImage {
    if img.width() < 320 {
        return img.clone();
    }
    let (w, h) = (img.width() / 2, img.height() / 2);
    let mut out = RgbImage::new(w, h, [0, 0, 0]);
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0u32; 3];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = &img[(2 * x + dx, 2 * y + dy)];
                for c in 0..3 {
                    sum[c] += p[c] as u32;
                }
            }
            out[(x, y)] = sum.map(|s| (s / 4) as u8);
        }
    }
    out
}

/// One line of the sweep's reduction plot: (x = the setting's value index, reduction %, its
/// 95 % CI, the ground truth's reduction %).
pub struct ReductionSeries {
    pub label: String,
    pub points: Vec<ReductionPoint>,
}

pub type ReductionPoint = (usize, f64, Option<(f64, f64)>, Option<f64>);

/// A method's mean per iteration: (method, [(iteration, mean)]).
pub type Curve = (String, Vec<(u32, f64)>);

/// One small multiple: its title and its curves.
pub type Panel = (String, Vec<Curve>);

/// The reduction against one swept setting: each series a method against its baseline (and
/// the other settings), filled dots with CI bars perceived, hollow ones by ground truth.
pub fn reduction_by_setting(
    dir: &Path,
    name: &str,
    axis: &str,
    values: &[String],
    series: &[ReductionSeries],
) -> Result<(), String> {
    ensure_font()?;
    both_formats(
        dir,
        name,
        |a| draw_reduction(a, axis, values, series),
        |a| draw_reduction(a, axis, values, series),
    )
}

fn draw_reduction<DB: DrawingBackend>(
    area: DrawingArea<DB, Shift>,
    axis: &str,
    values: &[String],
    series: &[ReductionSeries],
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    let (lo, hi) = padded(series.iter().flat_map(|s| {
        s.points.iter().flat_map(|&(_, y, ci, gt)| {
            [Some(y), ci.map(|c| c.0), ci.map(|c| c.1), gt, Some(0.0)]
                .into_iter()
                .flatten()
        })
    }));
    let n = values.len().max(1);
    let mut chart = ChartBuilder::on(&area)
        .caption(
            format!("Reduction against the baseline, by {axis}"),
            (FONT, 24),
        )
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), lo..hi)
        .map_err(err)?;
    let labels = values.to_vec();
    chart
        .configure_mesh()
        .x_desc(axis)
        .x_labels(n * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("reduction (%)")
        .label_style((FONT, 18))
        .axis_desc_style((FONT, 20))
        .draw()
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            [(-0.5, 0.0), (n as f64 - 0.5, 0.0)],
            BLACK.mix(0.4).stroke_width(1),
        ))
        .map_err(err)?;
    let k = series.len().max(1) as f64;
    for (i, s) in series.iter().enumerate() {
        let c = colour(i);
        // side by side within a value, so CI bars do not hide each other
        let dx = if k > 1.0 {
            (i as f64 / (k - 1.0) - 0.5) * 0.3
        } else {
            0.0
        };
        for &(x, _, ci, _) in &s.points {
            if let Some((a, b)) = ci {
                let x = x as f64 + dx;
                chart
                    .draw_series(LineSeries::new([(x, a), (x, b)], c.stroke_width(2)))
                    .map_err(err)?;
            }
        }
        chart
            .draw_series(
                s.points
                    .iter()
                    .map(|&(x, y, _, _)| Circle::new((x as f64 + dx, y), 6, c.filled())),
            )
            .map_err(err)?
            .label(s.label.as_str())
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, c.filled()));
        chart
            .draw_series(s.points.iter().filter_map(|&(x, _, _, gt)| {
                gt.map(|g| Circle::new((x as f64 + dx, g), 6, c.stroke_width(2)))
            }))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Every point's convergence curves (mean per iteration, one line per method) as a grid of
/// small panels sharing one scale.
pub fn small_multiples(dir: &Path, name: &str, panels: &[Panel]) -> Result<(), String> {
    ensure_font()?;
    let cols = (panels.len() as f64).sqrt().ceil().max(1.0) as usize;
    let rows = panels.len().div_ceil(cols);
    let size = ((cols * 360) as u32, (rows * 250) as u32 + 40);
    both_formats_sized(
        dir,
        name,
        size,
        |a| draw_multiples(a, panels, rows, cols),
        |a| draw_multiples(a, panels, rows, cols),
    )
}

fn draw_multiples<DB: DrawingBackend>(
    area: DrawingArea<DB, Shift>,
    panels: &[Panel],
    rows: usize,
    cols: usize,
) -> Result<(), String> {
    area.fill(&WHITE).map_err(err)?;
    // the methods' colours, the same in every panel
    let mut methods: Vec<&str> = Vec::new();
    for (_, curves) in panels {
        for (m, _) in curves {
            if !methods.contains(&m.as_str()) {
                methods.push(m);
            }
        }
    }
    let (legend, grid) = area.split_vertically(40);
    let mut x = 10;
    for (i, m) in methods.iter().enumerate() {
        legend
            .draw(&Rectangle::new([(x, 14), (x + 24, 26)], colour(i).filled()))
            .map_err(err)?;
        legend
            .draw(&Text::new(m.to_string(), (x + 30, 10), (FONT, 18)))
            .map_err(err)?;
        x += 40 + 10 * m.len() as i32;
    }
    let last = panels
        .iter()
        .flat_map(|p| p.1.iter().flat_map(|c| c.1.iter().map(|q| q.0)))
        .max()
        .unwrap_or(1)
        .max(1);
    let (lo, hi) = padded(
        panels
            .iter()
            .flat_map(|p| p.1.iter().flat_map(|c| c.1.iter().map(|q| q.1))),
    );
    for (cell, (title, curves)) in grid.split_evenly((rows, cols)).into_iter().zip(panels) {
        let mut chart = ChartBuilder::on(&cell)
            .caption(title.as_str(), (FONT, 15))
            .margin(8)
            .x_label_area_size(24)
            .y_label_area_size(44)
            .build_cartesian_2d(0f64..last as f64, lo..hi)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_labels(4)
            .y_labels(4)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.2}"))
            .label_style((FONT, 12))
            .draw()
            .map_err(err)?;
        for (m, points) in curves {
            let i = methods.iter().position(|x| x == m).unwrap_or(0);
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|&(it, y)| (it as f64, y)),
                    colour(i).stroke_width(2),
                ))
                .map_err(err)?;
        }
    }
    Ok(())
}
