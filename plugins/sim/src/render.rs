//! The renderer: a shaded head with simple face features (cached per view), then z-buffered,
//! anti-aliased strand polylines with per-strand colour and Kajiya–Kay-like shading, then
//! camera noise. Also produces the ground truth: hair mask, directed orientation, arc length.

use crate::hair::Hair;
use crate::head::{self, HeadPose, BROW, EYE, MOUTH, NOSE_HEIGHT, NOSE_TIP_ELEVATION, RADII};
use hairloop_api::{Intrinsics, Landmarks, Vec2, Vec3};
use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use std::f32::consts::TAU;

/// Colours and light of one rendering.
#[derive(Clone, Debug, PartialEq)]
pub struct Appearance {
    /// Linear-ish RGB in 0..255.
    pub hair: [f32; 3],
    pub skin: [f32; 3],
    /// Unit direction towards the light, camera frame.
    pub light: Vec3,
    /// The painted scalp's edge, raised from [`head::hairline`] by this (the head's own
    /// `hair.hairline`), radians of elevation.
    pub hairline: f64,
    /// The fibres' cuticle tilt, radians (`hair.cuticle_tilt_deg`).
    pub cuticle_tilt: f64,
}

/// The head without hair, as seen from the camera: shaded RGB and depth (∞ where empty).
#[derive(Clone, Debug)]
pub struct FaceLayer {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
    pub depth: Vec<f32>,
}

/// A rendered frame before noise: colour, depth and the per-pixel truth of the visible hair.
#[derive(Clone, Debug)]
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
    /// Metres; ∞ where nothing was hit.
    pub depth: Vec<f32>,
    pub hair: Vec<bool>,
    /// Directed image angle (root → tip) of the visible strand, [0, 2π).
    pub angle: Vec<f32>,
    /// Arc length from the visible strand's root, millimetres.
    pub arc: Vec<f32>,
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn mix(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// Height of the nose above the ellipsoid at face coordinates (u, v) in metres
/// (u = azimuth × half width, v = elevation × half height).
fn nose_height(u: f64, v: f64) -> f64 {
    let tip = NOSE_TIP_ELEVATION * RADII[1];
    let bridge = 0.05 * RADII[1];
    let along = if v >= tip {
        ((bridge - v) / (bridge - tip)).clamp(0.0, 1.0).powf(1.6)
    } else {
        (-((v - tip) / 0.007).powi(2)).exp()
    };
    let width = 0.006 + 0.005 * along;
    NOSE_HEIGHT * along * (-(u / width).powi(2)).exp()
}

/// Skin albedo (0..1 per channel) at surface coordinates, with eyes, brows, nostrils and lips,
/// and the scalp's colour above the hairline.
fn albedo(phi: f64, lambda: f64, look: &Appearance) -> [f64; 3] {
    let skin = look.skin.map(|c| c as f64 / 255.0);
    let hair = look.hair.map(|c| c as f64 / 255.0);
    let u = phi * RADII[0];
    let v = lambda * RADII[1];
    let line = head::hairline(phi) + look.hairline;
    if lambda > line - 0.015 || phi.abs() > 1.5 && lambda > -0.2 {
        // painted scalp of a mannequin: dark, hair-tinted
        let t = smoothstep(line - 0.015, line + 0.03, lambda);
        return mix(skin, hair.map(|c| c * 0.55), 0.45 + 0.45 * t);
    }
    let mut c = skin;
    // eyes
    let (eu, ev) = (EYE.0 * RADII[0], EYE.1 * RADII[1]);
    let du = u.abs() - eu;
    let dv = v - ev;
    let (au, av) = (0.0125, 0.0055);
    let lid = av * (1.0 - (du / au).powi(2)).max(0.0).sqrt();
    if du.abs() < au + 0.002 && dv.abs() < av + 0.003 {
        let inside = smoothstep(0.0006, -0.0003, dv.abs() - lid);
        let r = (du * du + dv * dv).sqrt();
        let mut eye = [0.93, 0.91, 0.88];
        eye = mix(eye, [0.28, 0.19, 0.12], smoothstep(0.0052, 0.0046, r));
        eye = mix(eye, [0.03, 0.03, 0.03], smoothstep(0.0023, 0.0018, r));
        c = mix(c, eye, inside);
        // upper lid line
        let line = smoothstep(0.0009, 0.0003, (dv - lid).abs()) * (lid > 0.0) as u8 as f64;
        c = mix(c, [0.15, 0.1, 0.08], line * 0.9);
    }
    // brows: an arched band, thinning towards the temple
    let (bu, bv) = (BROW.0 * RADII[0], BROW.1 * RADII[1]);
    let du = u.abs() - bu;
    if du.abs() < 0.023 {
        let t = du / 0.021;
        let centre = bv + 0.003 * (1.0 - t * t);
        let half = 0.0022 * (1.0 - 0.5 * ((t + 1.0) / 2.0)).max(0.2);
        let w = smoothstep(half + 0.0005, half - 0.0003, (v - centre).abs())
            * smoothstep(1.08, 0.95, t.abs());
        c = mix(c, hair.map(|x| x * 0.6), w * 0.95);
    }
    // nostrils
    let nv = NOSE_TIP_ELEVATION * RADII[1] - 0.0045;
    let nd = ((u.abs() - 0.0055) / 0.0028).powi(2) + ((v - nv) / 0.0016).powi(2);
    if nd < 1.5 {
        c = mix(c, [0.25, 0.13, 0.1], smoothstep(1.2, 0.8, nd) * 0.85);
    }
    // lips
    let (mu, mv) = (MOUTH.0 * RADII[0], MOUTH.1 * RADII[1]);
    let lips = (u / mu).powi(2) + ((v - mv) / 0.0058).powi(2);
    if lips < 1.3 {
        c = mix(c, [0.72, 0.36, 0.36], smoothstep(1.1, 0.85, lips));
        let line =
            smoothstep(0.0009, 0.0002, (v - mv).abs()) * smoothstep(1.0, 0.8, (u / mu).abs());
        c = mix(c, [0.35, 0.14, 0.14], line);
    }
    c
}

/// Renders the head (ellipsoid with a nose bump, and a neck) into a colour and depth layer.
pub fn render_face(k: &Intrinsics, pose: &HeadPose, look: &Appearance) -> FaceLayer {
    let (w, h) = (k.width, k.height);
    let mut rgb = vec![[0.0f32; 3]; w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    let r = Vec3::new(RADII[0], RADII[1], RADII[2]);
    let origin = pose.to_local(&Vec3::zeros());
    let o = origin.component_div(&r);
    let light_local = pose.dir_to_local(&look.light);
    let skin = look.skin.map(|c| c as f64 / 255.0);
    for y in 0..h {
        for x in 0..w {
            let idx = y * w + x;
            let ray = Vec3::new((x as f64 - k.cx) / k.fx, (y as f64 - k.cy) / k.fy, 1.0);
            // background: a soft vertical gradient
            let g = 0.55 + 0.2 * (y as f64 / h as f64);
            let mut colour = [g * 0.82, g * 0.86, g * 0.9];
            let dl = pose.dir_to_local(&ray) / pose.scale;
            let d = dl.component_div(&r);
            let a = d.dot(&d);
            let b = o.dot(&d);
            let c = o.dot(&o) - 1.0;
            let disc = b * b - a * c;
            let mut hit = None;
            if disc >= 0.0 {
                let t = (-b - disc.sqrt()) / a;
                if t > 0.0 {
                    hit = Some((t, origin + dl * t, false));
                }
            }
            // the neck: a vertical cylinder below the head
            if hit.is_none() {
                if let Some(t) = neck_hit(&origin, &dl) {
                    hit = Some((t, origin + dl * t, true));
                }
            }
            if let Some((t, p, is_neck)) = hit {
                let (n, albedo) = if is_neck {
                    let n = Vec3::new(p.x, 0.0, p.z - NECK_Z).normalize();
                    let shadow = 0.55 + 0.45 * smoothstep(0.125, 0.09, p.y);
                    (n, skin.map(|c| c * shadow))
                } else {
                    let (phi, lambda) = head::coords(&p);
                    let mut n = head::normal(&p);
                    let (u, v) = (phi * RADII[0], lambda * RADII[1]);
                    if u.abs() < 0.02 && v < 0.01 && v > -0.035 {
                        // nose bump: tilt the normal by the height field's slope
                        let e = 0.0004;
                        let hu = (nose_height(u + e, v) - nose_height(u - e, v)) / (2.0 * e);
                        let hv = (nose_height(u, v + e) - nose_height(u, v - e)) / (2.0 * e);
                        let (side, down) = head::tangents(phi, lambda);
                        // softened: a full-strength slope shades the underside too darkly
                        n = (n - (side * hu - down * hv) * 0.6).normalize();
                    }
                    (n, albedo(phi, lambda, look))
                };
                let lambert = n.dot(&light_local).max(0.0);
                let shade = 0.32 + 0.68 * lambert;
                colour = albedo.map(|c| c * shade);
                depth[idx] = (t * ray.z) as f32;
            }
            rgb[idx] = colour.map(|c| (c * 255.0) as f32);
        }
    }
    FaceLayer {
        width: w,
        height: h,
        rgb,
        depth,
    }
}

const NECK_Z: f64 = 0.012;
const NECK_RADIUS: f64 = 0.05;

fn neck_hit(o: &Vec3, d: &Vec3) -> Option<f64> {
    let (ox, oz) = (o.x, o.z - NECK_Z);
    let a = d.x * d.x + d.z * d.z;
    let b = ox * d.x + oz * d.z;
    let c = ox * ox + oz * oz - NECK_RADIUS * NECK_RADIUS;
    let disc = b * b - a * c;
    if disc < 0.0 || a < 1e-12 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    let y = o.y + d.y * t;
    (t > 0.0 && y > 0.07 && y < 0.3).then_some(t)
}

/// Renders the hair over `face`. With `colour == false` only the truth layers are produced.
pub fn render_hair(
    k: &Intrinsics,
    pose: &HeadPose,
    look: &Appearance,
    hair: &Hair,
    face: &FaceLayer,
    width_px: f64,
    colour: bool,
) -> Frame {
    let mut f = Frame::new(k.width, k.height);
    render_hair_into(&mut f, k, pose, look, hair, face, width_px, colour);
    f
}

impl Frame {
    /// An empty frame of the given size.
    pub fn new(width: usize, height: usize) -> Frame {
        let n = width * height;
        Frame {
            width,
            height,
            rgb: vec![[0.0; 3]; n],
            depth: vec![f32::INFINITY; n],
            hair: vec![false; n],
            angle: vec![0.0; n],
            arc: vec![f32::NAN; n],
        }
    }
}

/// [`render_hair`] into a frame of the camera's size, reusing its buffers (captures repeat
/// many times; fresh multi-megabyte buffers each time cost page faults).
#[allow(clippy::too_many_arguments)]
pub fn render_hair_into(
    f: &mut Frame,
    k: &Intrinsics,
    pose: &HeadPose,
    look: &Appearance,
    hair: &Hair,
    face: &FaceLayer,
    width_px: f64,
    colour: bool,
) {
    let (w, h) = (k.width, k.height);
    if f.width != w || f.height != h {
        *f = Frame::new(w, h);
    }
    if colour {
        f.rgb.copy_from_slice(&face.rgb);
    }
    f.depth.copy_from_slice(&face.depth);
    f.hair.fill(false);
    f.angle.fill(0.0);
    f.arc.fill(f32::NAN);
    let n = hair.particles;
    let hw = (width_px / 2.0) as f32;
    let reach = hw + 0.5;
    let inv_hw = 1.0 / hw.max(0.5);
    let light = look.light;
    let base = look.hair;
    let lobes = Lobes::of(look.cuticle_tilt);
    let mut pts: Vec<(f32, f32, f32)> = Vec::with_capacity(n);
    let mut cam: Vec<Vec3> = Vec::with_capacity(n);
    for i in 0..hair.strands {
        let strand = hair.strand(i);
        pts.clear();
        cam.clear();
        for p in strand {
            let c = pose.to_camera(p);
            let px = k.project(&c);
            pts.push((px.x as f32, px.y as f32, c.z as f32));
            cam.push(c);
        }
        let tone = hair.tone[i];
        let seg_mm = (hair.seg_len[i] * 1000.0 * pose.scale) as f32;
        for j in 0..n - 1 {
            let (ax, ay, az) = pts[j];
            let (bx, by, bz) = pts[j + 1];
            let (ex, ey) = (bx - ax, by - ay);
            let len2 = ex * ex + ey * ey;
            let angle = {
                let a = ey.atan2(ex);
                if a < 0.0 {
                    a + TAU
                } else {
                    a
                }
            };
            let rgb = if colour {
                strand_colour(
                    &cam[j],
                    &cam[j + 1],
                    &strand[j + 1],
                    pose,
                    &light,
                    base,
                    tone,
                    &lobes,
                )
            } else {
                [0.0; 3]
            };
            // non-negative after the clamps, so truncation is the floor (no libm call)
            let x0 = (ax.min(bx) - reach).max(0.0) as i64;
            let x1 = ((ax.max(bx) + reach).max(-1.0) as i64 + 1).min(w as i64 - 1);
            let y0 = (ay.min(by) - reach).max(0.0) as i64;
            let y1 = ((ay.max(by) + reach).max(-1.0) as i64 + 1).min(h as i64 - 1);
            if x0 > x1 || y0 > y1 {
                continue;
            }
            if len2 < 1e-6 {
                continue;
            }
            let len = len2.sqrt();
            // along a row, the position along the segment (t) and the signed distance from its
            // line (c) are linear in x, so the covered pixels of each row are one exact span;
            // segments are extended half a pixel at both ends so consecutive ones join
            let (t_dx, c_dx) = (ex / len2, ey / len);
            let t_ext = 0.5 / len;
            let arc0 = seg_mm * j as f32;
            for y in y0..=y1 {
                let py = y as f32 - ay;
                let t_at0 = (-ax * ex + py * ey) / len2;
                let c_at0 = (-ax * ey - py * ex) / len;
                let (mut lo, mut hi) = (x0 as f32, x1 as f32);
                if t_dx.abs() > 1e-9 {
                    let p = (-t_ext - t_at0) / t_dx;
                    let q = (1.0 + t_ext - t_at0) / t_dx;
                    lo = lo.max(p.min(q));
                    hi = hi.min(p.max(q));
                } else if !(-t_ext..=1.0 + t_ext).contains(&t_at0) {
                    continue;
                }
                if c_dx.abs() > 1e-9 {
                    let p = (-reach - c_at0) / c_dx;
                    let q = (reach - c_at0) / c_dx;
                    lo = lo.max(p.min(q));
                    hi = hi.min(p.max(q));
                } else if c_at0.abs() >= reach {
                    continue;
                }
                if lo > hi {
                    continue;
                }
                // lo ≥ x0 ≥ 0, so truncation then +1 is a ceiling (up to exact integers)
                let xs = (lo as i64 + (lo.fract() > 0.0) as i64).max(x0);
                let xe = (hi as i64).min(x1);
                let row = y as usize * w;
                for x in xs..=xe {
                    let t = (t_at0 + x as f32 * t_dx).clamp(0.0, 1.0);
                    let d = (c_at0 + x as f32 * c_dx).abs();
                    if d >= reach {
                        continue;
                    }
                    let idx = row + x as usize;
                    let z = az + t * (bz - az);
                    if z >= f.depth[idx] {
                        continue;
                    }
                    let cover = (reach - d).min(1.0);
                    if colour {
                        // a round strand: brighter along its middle
                        let q = (d * inv_hw).min(1.0);
                        let profile = 1.0 - 0.38 * q * q;
                        let dst = &mut f.rgb[idx];
                        for c in 0..3 {
                            dst[c] += (rgb[c] * profile - dst[c]) * cover;
                        }
                    }
                    if cover >= 0.5 {
                        f.depth[idx] = z;
                        f.hair[idx] = true;
                        f.angle[idx] = angle;
                        f.arc[idx] = arc0 + t * seg_mm;
                    }
                }
            }
        }
    }
}

/// The highlight lobes of [`strand_colour`] for a cuticle tilt (radians): the cosine and sine of
/// each lobe's shift, worked out once a render. The white lobe peaks where the half vector leans
/// 2 × the tilt towards the root; with a tilt, a hair-coloured one (light through the fibre and
/// back) where it leans 3 × the tilt towards the tip, wider and fainter (Marschner et al. 2003's
/// R and TRT lobes). At tilt 0: Kajiya–Kay's single lobe, exactly.
struct Lobes {
    white: (f64, f64),
    coloured: Option<(f64, f64)>,
}

impl Lobes {
    fn of(tilt: f64) -> Lobes {
        let shift = |a: f64| (a.cos(), a.sin());
        Lobes {
            white: shift(-2.0 * tilt),
            coloured: (tilt != 0.0).then(|| shift(3.0 * tilt)),
        }
    }
}

/// Kajiya–Kay-like colour of a segment from camera-frame `a` (nearer the root) to `b`, with the
/// highlight `lobes`; `local_b` (head frame) gives the height above the scalp for a little
/// self-shadowing of the under layers.
#[allow(clippy::too_many_arguments)]
fn strand_colour(
    a: &Vec3,
    b: &Vec3,
    local_b: &Vec3,
    pose: &HeadPose,
    light: &Vec3,
    base: [f32; 3],
    tone: f32,
    lobes: &Lobes,
) -> [f32; 3] {
    let t = (b - a).normalize();
    let view = (-(a + b) * 0.5).normalize();
    let tl = t.dot(light);
    let diffuse = (1.0 - tl * tl).max(0.0).sqrt();
    let half = (light + view).normalize();
    // sine and cosine of the half vector's lean along the strand, towards the tip
    let th = t.dot(&half);
    let cos_lean = (1.0 - th * th).max(0.0).sqrt();
    // cos(lean - shift)
    let lobe = |(cos, sin): (f64, f64)| (cos_lean * cos + th * sin).max(0.0);
    let spec = lobe(lobes.white).powi(48);
    let coloured = lobes.coloured.map_or(0.0, |l| 0.5 * lobe(l).powi(12));
    // light reaching the hair also depends on which way the head surface faces
    let n = pose.dir_to_camera(&head::normal(local_b));
    let facing = 0.35 + 0.65 * n.dot(light).max(0.0);
    let height = head::height(local_b);
    let occlusion = 0.62 + 0.38 * (height / 0.004).clamp(0.0, 1.0);
    let k = ((0.28 + 0.72 * diffuse * facing) * occlusion) as f32 * tone;
    let s = (spec * facing * occlusion) as f32 * 70.0;
    let c = (coloured * facing * occlusion) as f32 * 70.0 / 255.0;
    [
        base[0] * (k + c) + s,
        base[1] * (k + c) + s * 0.95,
        base[2] * (k + c) + s * 0.85,
    ]
}

/// The landmarks of the head at `pose`, in pixels.
pub fn landmarks(k: &Intrinsics, pose: &HeadPose) -> Landmarks {
    let mut points: Vec<(&str, Vec2)> = head::face_features()
        .iter()
        .map(|f| (f.name, k.project(&pose.to_camera(&head::feature_point(f)))))
        .collect();
    // image-left/right convention: swap a pair if the head is turned so far they cross
    for (l, r) in [
        (Landmarks::LEFT_EYE, Landmarks::RIGHT_EYE),
        (Landmarks::LEFT_BROW, Landmarks::RIGHT_BROW),
        (Landmarks::MOUTH_LEFT, Landmarks::MOUTH_RIGHT),
    ] {
        let li = points.iter().position(|p| p.0 == l).unwrap_or(0);
        let ri = points.iter().position(|p| p.0 == r).unwrap_or(0);
        if points[li].1.x > points[ri].1.x {
            let (a, b) = (points[li].1, points[ri].1);
            points[li].1 = b;
            points[ri].1 = a;
        }
    }
    let mut out = Landmarks::default();
    for (name, p) in points {
        out.insert(name, p);
    }
    out
}

/// 4096 samples of a unit normal distribution at evenly spaced quantiles (inverse CDF by
/// bisection of the error function's series-free approximation), for table-driven noise.
fn normal_table() -> &'static [f32; 4096] {
    static TABLE: std::sync::OnceLock<[f32; 4096]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0.0f32; 4096];
        for (i, v) in t.iter_mut().enumerate() {
            let q = (i as f64 + 0.5) / 4096.0;
            // bisection on the logistic-corrected CDF approximation Φ(x) ≈ 1/(1+e^(−1.702x))
            let (mut lo, mut hi) = (-6.0f64, 6.0f64);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if 1.0 / (1.0 + (-1.702 * mid).exp()) < q {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            *v = (0.5 * (lo + hi)) as f32;
        }
        // rescale to unit variance exactly
        let var = t.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / 4096.0;
        let k = (1.0 / var.sqrt()) as f32;
        t.iter_mut().for_each(|v| *v *= k);
        t
    })
}

/// Quantises a frame to 8-bit RGB with camera noise, and its depth with depth noise
/// (0 where nothing was hit). One 64-bit draw gives a pixel's four noise samples.
pub fn finish(
    frame: &Frame,
    rgb_sigma: f64,
    depth_sigma: f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<[u8; 3]>, Vec<f32>) {
    let n = frame.width * frame.height;
    let table = normal_table();
    let (rs, ds) = (rgb_sigma as f32, depth_sigma as f32);
    let mut rgb = Vec::with_capacity(n);
    let mut depth = Vec::with_capacity(n);
    for (c, &z) in frame.rgb.iter().zip(&frame.depth) {
        let r = rng.next_u64();
        let g = |k: u32| table[((r >> (12 * k)) & 4095) as usize];
        // clamp, then +0.5 and truncate: rounding without a libm call per channel
        let q = |v: f32| ((v.clamp(0.0, 255.0)) + 0.5) as u8;
        rgb.push([
            q(c[0] + g(0) * rs),
            q(c[1] + g(1) * rs),
            q(c[2] + g(2) * rs),
        ]);
        depth.push(if z.is_finite() {
            (z + g(3) * ds).max(0.0)
        } else {
            0.0
        });
    }
    (rgb, depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A strand's colour seen from its root's end and from its tip's, over segments of every
    /// direction in the image plane and a few depths: the largest difference, 8-bit levels.
    fn largest_change_on_reversal(tilt: f64) -> f32 {
        let pose = HeadPose::new([0.0; 3], [0.0; 3], 1.0);
        let light = Vec3::new(-0.35, -0.6, -1.0).normalize();
        let base = [92.0, 62.0, 40.0];
        let on_scalp = Vec3::new(0.0, 0.09, 0.02);
        let lobes = Lobes::of(tilt);
        let mut largest = 0.0f32;
        for i in 0..72 {
            let turn = i as f64 * 5f64.to_radians();
            for lean in [-0.6, -0.2, 0.0, 0.3, 0.7] {
                let a = Vec3::new(0.0, -0.05, 0.40);
                let b = a + Vec3::new(turn.cos(), turn.sin(), lean) * 0.004;
                let forth = strand_colour(&a, &b, &on_scalp, &pose, &light, base, 1.0, &lobes);
                let back = strand_colour(&b, &a, &on_scalp, &pose, &light, base, 1.0, &lobes);
                for c in 0..3 {
                    largest = largest.max((forth[c] - back[c]).abs());
                }
            }
        }
        largest
    }

    #[test]
    fn only_a_cuticle_tilt_shades_a_strand_differently_from_its_root_and_its_tip() {
        assert_eq!(
            largest_change_on_reversal(0.0),
            0.0,
            "Kajiya–Kay: no way along"
        );
        let tilted = largest_change_on_reversal(3.5f64.to_radians());
        assert!(tilted > 10.0, "{tilted} levels");
    }
}
