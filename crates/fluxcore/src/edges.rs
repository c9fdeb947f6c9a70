//! Edge indicator (edge stopping) functions and their fusion (Section IV).
//!
//! * `g_IR = exp(-|grad(G_sigma * I_IR)| / s_IR)` (eq. 17);
//! * the colour structure tensor `J_C` of the smoothed R, G, B channels (eq. 18), its
//!   eigenvalues (eq. 19) and a colour edge function of them: the Beltrami colour metric
//!   `det(I_2 + J_C) = 1 + trace(J_C) + det(J_C)` (eqs. 20–23, the default), Cumani
//!   `max(lambda)` (eq. 26), Harris `det - k trace^2` (eq. 24) or Shi-Tomasi `min(lambda)`
//!   (eq. 25), turned into `g_RGB = exp(-|f|)`;
//! * the fusion `g_F = min(g_IR, g_RGB)` (eq. 27), IR-only and RGB-only modes for
//!   ablations, and the tensor fusion the paper mentions (IR as a fourth, weighted channel of
//!   `J_C`).
//!
//! # Contrast scales
//! Raw gradients of 8-bit images are tens of grey levels per pixel at object boundaries, so
//! `exp(-|grad|)` would be ~0 on every faint texture line and useless as a stopping function.
//! Gradients are therefore divided by a contrast scale in input units per pixel before the
//! exponential: `s_IR` (`ir_contrast`) and `s_RGB` (`rgb_contrast`). The defaults follow from
//! the gradients of the generator's scenes and the OTCBVS pairs (8-bit, sigma = 1), with IR
//! as the decisive stop (thermal outlines are sharp and cast shadows do not show in IR) and
//! colour as the one that completes it where IR contrast is weak:
//! * the smoothed IR gradient is about 0.8 grey levels/px on the background (median) and
//!   about 10 at people's outlines, so `s_IR = 2.5` gives `g_IR` ~ 0.73 on the background
//!   and ~ 0.02 on outlines;
//! * the RGB gradient norm over the three channels (`sqrt(trace J_C)`, so that an edge gives
//!   `g_RGB ~ exp(-(norm / s_RGB)^2)`) is about 3 on the background, up to 18 on paving
//!   joints, 21–28 at the edges of cast shadows and 37–48 at outlines (medians), so
//!   `s_RGB = 25` gives `g_RGB` ~ 1 on the background, ~ 0.6 on joints, ~ 0.4 on shadow
//!   edges (the contour slows there but passes) and ~ 0.03–0.1 on outlines.
//!
//! A sharper IR stop makes vehicles keep their shadow between the wheels, a weaker colour
//! one lets contours pass the outlines of people in shadow; the measurements behind these
//! values are in `docs/performance.md`. For uint16 or float input scale both by the ratio of
//! your units to 8-bit grey levels.
//!
//! The paper's Beltrami function `exp(-|det E|)` is at most `1/e` (det E >= 1); we use
//! `exp(-(det E - 1))` so that `g_RGB` is normalised to (0, 1] as eq. 27 requires (flat
//! regions give 1), which only rescales it by `e`.

use ndarray::{Array2, ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use crate::dispatch;
use crate::error::{Error, Result};
use crate::frame::{ColorView, FrameView, Pixel, Rect};

/// Colour edge function of the structure tensor's eigenvalues (Fig. 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorEdge {
    /// Determinant of the Beltrami colour metric tensor (eqs. 20–23); the paper's choice.
    #[default]
    Beltrami,
    /// Cumani: the largest eigenvalue (eq. 26).
    Cumani,
    /// Harris: `det(J_C) - k trace(J_C)^2` (eq. 24), `k` = `harris_k`.
    Harris,
    /// Shi-Tomasi: the smallest eigenvalue (eq. 25); responds mainly to corners.
    ShiTomasi,
}

impl ColorEdge {
    /// Every colour edge function, in a fixed order.
    pub const ALL: [ColorEdge; 4] = [
        ColorEdge::Beltrami,
        ColorEdge::Cumani,
        ColorEdge::Harris,
        ColorEdge::ShiTomasi,
    ];

    /// The name used in configs and in Python (`"beltrami"`, `"cumani"`, `"harris"`,
    /// `"shi_tomasi"`).
    pub fn as_str(self) -> &'static str {
        match self {
            ColorEdge::Beltrami => "beltrami",
            ColorEdge::Cumani => "cumani",
            ColorEdge::Harris => "harris",
            ColorEdge::ShiTomasi => "shi_tomasi",
        }
    }
}

impl std::str::FromStr for ColorEdge {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        ColorEdge::ALL
            .into_iter()
            .find(|c| c.as_str() == s)
            .ok_or_else(|| {
                Error::Config(format!(
                    "unknown color_edge {s:?}; use one of: beltrami, cumani, harris, shi_tomasi"
                ))
            })
    }
}

/// How the IR and colour indicators are fused into `g_F`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fusion {
    /// `g_F = min(g_IR, g_RGB)` (eq. 27); the paper's choice.
    #[default]
    Min,
    /// `g_F = g_IR` (ablation).
    Ir,
    /// `g_F = g_RGB` (ablation).
    Rgb,
    /// IR as a fourth channel of the structure tensor, weighted by `ir_weight`; `g_F` is the
    /// colour edge function of the joint tensor.
    Tensor,
}

impl Fusion {
    /// Every fusion mode, in a fixed order.
    pub const ALL: [Fusion; 4] = [Fusion::Min, Fusion::Ir, Fusion::Rgb, Fusion::Tensor];

    /// The name used in configs and in Python (`"min"`, `"ir"`, `"rgb"`, `"tensor"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Fusion::Min => "min",
            Fusion::Ir => "ir",
            Fusion::Rgb => "rgb",
            Fusion::Tensor => "tensor",
        }
    }
}

impl std::str::FromStr for Fusion {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        Fusion::ALL
            .into_iter()
            .find(|c| c.as_str() == s)
            .ok_or_else(|| {
                Error::Config(format!(
                    "unknown fusion {s:?}; use one of: min, ir, rgb, tensor"
                ))
            })
    }
}

/// Parameters of the edge indicators (Section IV).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EdgeConfig {
    /// sigma: standard deviation of the Gaussian `G_sigma` applied before the gradient, in
    /// pixels (kernel radius `ceil(3 sigma)`); 0 disables smoothing.
    pub sigma: f32,
    /// `s_IR`: IR contrast scale, input units per pixel (see the module docs).
    pub ir_contrast: f32,
    /// Inside the [`Pipeline`](crate::Pipeline), `s_IR` is this many times the IR sensor's
    /// noise as the motion detector estimates it (`noise_sigma`), so that it follows the
    /// camera's gain and units (a 16-bit copy of a video gets the same edges); 0 keeps the
    /// fixed `ir_contrast`. The default 0.7 gives the fixed 2.5 on a sensor of noise 3.5.
    pub ir_noise_contrast: f32,
    /// `s_RGB`: colour contrast scale, input units per pixel (see the module docs).
    pub rgb_contrast: f32,
    /// Colour edge function (Fig. 2).
    pub color_edge: ColorEdge,
    /// k of the Harris function (eq. 24); the paper's Fig. 2 uses 0.5.
    pub harris_k: f32,
    /// Fusion of the two indicators.
    pub fusion: Fusion,
    /// Weight of the IR channel in the tensor fusion; 3 makes it count as much as the three
    /// colour channels together (the paper asks for IR to outweigh any single channel).
    pub ir_weight: f32,
}

impl Default for EdgeConfig {
    fn default() -> Self {
        EdgeConfig {
            sigma: 1.0,
            ir_contrast: 2.5,
            ir_noise_contrast: 0.7,
            rgb_contrast: 25.0,
            color_edge: ColorEdge::Beltrami,
            harris_k: 0.5,
            fusion: Fusion::Min,
            ir_weight: 3.0,
        }
    }
}

impl EdgeConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        let finite_pos = |v: f32, name: &str| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::Config(format!(
                    "{name} must be a finite number > 0, got {v}"
                )))
            }
        };
        if !(self.sigma.is_finite() && (0.0..=20.0).contains(&self.sigma)) {
            return Err(Error::Config(format!(
                "sigma must be in [0, 20] pixels, got {}",
                self.sigma
            )));
        }
        finite_pos(self.ir_contrast, "ir_contrast")?;
        if !(self.ir_noise_contrast.is_finite() && self.ir_noise_contrast >= 0.0) {
            return Err(Error::Config(format!(
                "ir_noise_contrast must be a finite number >= 0, got {}",
                self.ir_noise_contrast
            )));
        }
        finite_pos(self.rgb_contrast, "rgb_contrast")?;
        finite_pos(self.ir_weight, "ir_weight")?;
        if !(self.harris_k.is_finite() && self.harris_k >= 0.0) {
            return Err(Error::Config(format!(
                "harris_k must be a finite number >= 0, got {}",
                self.harris_k
            )));
        }
        Ok(())
    }
}

/// The three edge indicator images of one frame, each `H x W` in (0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeMaps {
    /// `g_IR` (eq. 17).
    pub g_ir: Array2<f32>,
    /// `g_RGB` (eq. 22 or an alternative); all ones without a colour frame.
    pub g_rgb: Array2<f32>,
    /// The fused `g_F` (eq. 27 or the chosen fusion); `g_IR` without a colour frame.
    pub g_f: Array2<f32>,
}

/// Scratch buffers for one rectangle's computation, reused between calls.
#[derive(Debug, Default, Clone)]
pub struct EdgeScratch {
    grad: GradScratch,
    cgx: Vec<f32>,
    cgy: Vec<f32>,
    ir_gx: Vec<f32>,
    ir_gy: Vec<f32>,
    j11: Vec<f32>,
    j12: Vec<f32>,
    j22: Vec<f32>,
}

/// Buffers of one smoothed-gradient computation.
#[derive(Debug, Default, Clone)]
struct GradScratch {
    patch: Vec<f32>,
    hpass: Vec<f32>,
    smooth: Vec<f32>,
}

/// The edge indicator stage: a validated config and its Gaussian kernel.
#[derive(Debug, Clone)]
pub struct EdgeIndicators {
    config: EdgeConfig,
    kernel: Vec<f32>,
    /// Where the colour frame shows the scene (`H x W`), when it was warped onto the IR
    /// grid; shared, since every blob's job reads it.
    coverage: Option<std::sync::Arc<Array2<bool>>>,
}

/// Normalised Gaussian weights for offsets `-r..=r`, `r = ceil(3 sigma)`.
fn gaussian_kernel(sigma: f32) -> Vec<f32> {
    if sigma <= 0.0 {
        return vec![1.0];
    }
    let r = (3.0 * f64::from(sigma)).ceil() as i64;
    let s2 = 2.0 * f64::from(sigma) * f64::from(sigma);
    let raw: Vec<f64> = (-r..=r).map(|k| (-((k * k) as f64) / s2).exp()).collect();
    let sum: f64 = raw.iter().sum();
    raw.iter().map(|v| (v / sum) as f32).collect()
}

/// Which outputs a rectangle computation fills.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Want {
    /// Only `g_F`.
    Fused,
    /// `g_IR`, `g_RGB` and `g_F`.
    All,
}

impl EdgeIndicators {
    /// Validates `config` and prepares the kernel.
    ///
    /// # Errors
    /// [`Error::Config`] when a value is out of range.
    pub fn new(config: EdgeConfig) -> Result<Self> {
        config.validate()?;
        Ok(EdgeIndicators {
            kernel: gaussian_kernel(config.sigma),
            config,
            coverage: None,
        })
    }

    /// Takes `g_RGB` as flat (1, so that `g_F = g_IR` whatever the fusion) where
    /// `coverage` (`H x W`, the frames' size) is false: there the colour frame warped onto
    /// the IR grid repeats its border ([`crate::register`]) and shows no outline. `None`
    /// (the default) uses the colour frame everywhere; a map of another size than a frame
    /// is not used on it.
    pub fn set_coverage(&mut self, coverage: Option<Array2<bool>>) {
        self.coverage = coverage.map(std::sync::Arc::new);
    }

    /// The configuration.
    pub fn config(&self) -> &EdgeConfig {
        &self.config
    }

    /// Sets `s_IR` from the IR sensor's noise `sigma` when `ir_noise_contrast` asks for it
    /// (a `sigma` that is not a positive number keeps the current value).
    pub fn set_ir_noise(&mut self, sigma: f32) {
        let s = self.config.ir_noise_contrast * sigma;
        if self.config.ir_noise_contrast > 0.0 && s.is_finite() && s > 0.0 {
            self.config.ir_contrast = s;
        }
    }

    /// `g_IR`, `g_RGB` and `g_F` of a whole frame. Without `rgb`, `g_RGB` is all ones and
    /// `g_F = g_IR` whatever the fusion.
    ///
    /// # Errors
    /// [`Error::EmptyFrame`], [`Error::NonFinite`], or [`Error::ShapeMismatch`] when the
    /// colour frame's size differs from the IR frame's.
    pub fn compute(&self, ir: FrameView<'_>, rgb: Option<ColorView<'_>>) -> Result<EdgeMaps> {
        check_inputs(ir, rgb)?;
        let (h, w) = ir.dim();
        let mut maps = EdgeMaps {
            g_ir: Array2::zeros((h, w)),
            g_rgb: Array2::zeros((h, w)),
            g_f: Array2::zeros((h, w)),
        };
        let mut scratch = EdgeScratch::default();
        let (gi, gr, gf) = (
            maps.g_ir.as_slice_mut(),
            maps.g_rgb.as_slice_mut(),
            maps.g_f.as_slice_mut(),
        );
        match (gi, gr, gf) {
            (Some(gi), Some(gr), Some(gf)) => {
                self.rect(
                    ir,
                    rgb,
                    Rect::full(h, w),
                    &mut scratch,
                    Want::All,
                    gf,
                    gi,
                    gr,
                );
            }
            _ => return Err(Error::Config("internal: non-contiguous output".into())),
        }
        Ok(maps)
    }

    /// `g_F` on `rect` only (row-major, `rect.area()` values), exactly as [`compute`]
    /// would give there. Inputs must have been checked with [`check_inputs`].
    ///
    /// [`compute`]: EdgeIndicators::compute
    pub fn fused_rect(
        &self,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        rect: Rect,
        scratch: &mut EdgeScratch,
        g_f: &mut [f32],
    ) {
        self.rect(ir, rgb, rect, scratch, Want::Fused, g_f, &mut [], &mut []);
    }

    #[allow(clippy::too_many_arguments)]
    fn rect(
        &self,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        rect: Rect,
        s: &mut EdgeScratch,
        want: Want,
        g_f: &mut [f32],
        g_ir: &mut [f32],
        g_rgb: &mut [f32],
    ) {
        let n = rect.area();
        let cfg = &self.config;
        let use_ir = want == Want::All || rgb.is_none() || cfg.fusion != Fusion::Rgb;
        let use_rgb = rgb.is_some() && (want == Want::All || cfg.fusion != Fusion::Ir);
        if use_ir {
            resize(&mut s.ir_gx, n);
            resize(&mut s.ir_gy, n);
            let (g, gx, gy) = (&mut s.grad, &mut s.ir_gx, &mut s.ir_gy);
            dispatch!(ir, a => self.gradient(a, rect, g, gx, gy));
        }
        if let (true, Some(rgb)) = (use_rgb, rgb) {
            for v in [&mut s.j11, &mut s.j12, &mut s.j22, &mut s.cgx, &mut s.cgy] {
                resize(v, n);
            }
            s.j11.fill(0.0);
            s.j12.fill(0.0);
            s.j22.fill(0.0);
            let inv = 1.0 / (cfg.rgb_contrast * cfg.rgb_contrast);
            for c in 0..3 {
                let (g, gx, gy) = (&mut s.grad, &mut s.cgx, &mut s.cgy);
                dispatch!(rgb, a => self.gradient(a.index_axis(Axis(2), c), rect, g, gx, gy));
                for i in 0..n {
                    let (x, y) = (s.cgx[i], s.cgy[i]);
                    s.j11[i] += x * x * inv;
                    s.j12[i] += x * y * inv;
                    s.j22[i] += y * y * inv;
                }
            }
            if let Some(cov) = self.coverage.as_deref().filter(|c| c.dim() == rgb.dim()) {
                // A zero tensor: every colour edge function gives g_RGB = 1 there.
                let rw = rect.width().max(1);
                for (i, ((a, b), c)) in s.j11.iter_mut().zip(&mut s.j12).zip(&mut s.j22).enumerate()
                {
                    if !cov[(rect.y0 + i / rw, rect.x0 + i % rw)] {
                        (*a, *b, *c) = (0.0, 0.0, 0.0);
                    }
                }
            }
        }
        let (ir_gx, ir_gy, j11, j12, j22) = (&s.ir_gx, &s.ir_gy, &s.j11, &s.j12, &s.j22);
        let inv_ir = 1.0 / cfg.ir_contrast;
        let k = cfg.harris_k;
        let edge = cfg.color_edge;
        let wir = cfg.ir_weight * inv_ir * inv_ir;
        for i in 0..n {
            let gi = if use_ir {
                let (x, y) = (ir_gx[i], ir_gy[i]);
                (-(x * x + y * y).sqrt() * inv_ir).exp()
            } else {
                1.0
            };
            let gr = if use_rgb {
                color_g(edge, k, j11[i], j12[i], j22[i])
            } else {
                1.0
            };
            let gf = if rgb.is_none() {
                gi
            } else {
                match cfg.fusion {
                    Fusion::Min => gi.min(gr),
                    Fusion::Ir => gi,
                    Fusion::Rgb => gr,
                    Fusion::Tensor => {
                        let (x, y) = (ir_gx[i], ir_gy[i]);
                        color_g(
                            edge,
                            k,
                            j11[i] + wir * x * x,
                            j12[i] + wir * x * y,
                            j22[i] + wir * y * y,
                        )
                    }
                }
            };
            g_f[i] = gf;
            if want == Want::All {
                g_ir[i] = gi;
                g_rgb[i] = gr;
            }
        }
    }

    /// Gradient of the Gaussian-smoothed image at every pixel of `rect`: central
    /// differences of the smoothed image, which is edge-replicated outside the image (so
    /// half the one-sided difference on the image border); the input is edge-replicated
    /// for the smoothing.
    fn gradient<T: Pixel>(
        &self,
        img: ArrayView2<'_, T>,
        rect: Rect,
        s: &mut GradScratch,
        gx: &mut [f32],
        gy: &mut [f32],
    ) {
        let (h, w) = img.dim();
        let k = &self.kernel;
        let r = k.len() / 2;
        // Smoothed values are needed on rect grown by 1, clipped to the image.
        let ya = rect.y0.saturating_sub(1);
        let yb = (rect.y1 + 1).min(h);
        let xa = rect.x0.saturating_sub(1);
        let xb = (rect.x1 + 1).min(w);
        let (sh, sw) = (yb - ya, xb - xa);
        let (ph, pw) = (sh + 2 * r, sw + 2 * r);
        resize(&mut s.patch, ph * pw);
        resize(&mut s.hpass, ph * sw);
        resize(&mut s.smooth, sh * sw);
        // Edge-replicated input patch: the columns inside the image are copied, those
        // left and right of it repeat the edge pixel.
        let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
        let j0 = r.saturating_sub(xa).min(pw);
        let j1 = (w + r).saturating_sub(xa).clamp(j0, pw);
        let c0 = (xa + j0).saturating_sub(r);
        for i in 0..ph {
            let y = clamp(ya as isize + i as isize - r as isize, h);
            let row = img.row(y);
            let out = &mut s.patch[i * pw..(i + 1) * pw];
            out[..j0].fill(row[0].to_f32());
            for (o, v) in out[j0..j1].iter_mut().zip(row.iter().skip(c0)) {
                *o = v.to_f32();
            }
            out[j1..].fill(row[w - 1].to_f32());
        }
        // Horizontal pass: ph x sw, one tap at a time over whole rows (the same sums in
        // the same order as tap by tap per pixel, but long vector loops).
        for i in 0..ph {
            let src = &s.patch[i * pw..(i + 1) * pw];
            let dst = &mut s.hpass[i * sw..(i + 1) * sw];
            dst.fill(0.0);
            for (t, &kw) in k.iter().enumerate() {
                for (d, &v) in dst.iter_mut().zip(&src[t..t + sw]) {
                    *d += kw * v;
                }
            }
        }
        // Vertical pass: sh x sw.
        for i in 0..sh {
            let dst = &mut s.smooth[i * sw..(i + 1) * sw];
            dst.fill(0.0);
            for (t, &kw) in k.iter().enumerate() {
                let src = &s.hpass[(i + t) * sw..(i + t + 1) * sw];
                for (d, &v) in dst.iter_mut().zip(src) {
                    *d += kw * v;
                }
            }
        }
        // Central differences with the smoothed image edge-replicated: whole rows at once,
        // the image's first and last columns (where the neighbour outside is the pixel
        // itself) after.
        let smooth = &s.smooth;
        let rw = rect.width();
        if rw == 0 {
            return;
        }
        let j0 = rect.x0 - xa;
        for y in rect.y0..rect.y1 {
            let up = (y.saturating_sub(1) - ya) * sw;
            let down = ((y + 1).min(h - 1) - ya) * sw;
            let mid = (y - ya) * sw;
            let base = (y - rect.y0) * rw;
            let (up, down, row) = (
                &smooth[up + j0..up + j0 + rw],
                &smooth[down + j0..down + j0 + rw],
                &smooth[mid..mid + sw],
            );
            let gy = &mut gy[base..base + rw];
            for ((g, &d), &u) in gy.iter_mut().zip(down).zip(up) {
                *g = 0.5 * (d - u);
            }
            let gx = &mut gx[base..base + rw];
            // Pixel k has smoothed neighbours row[j0 + k - 1] and row[j0 + k + 1].
            let k0 = usize::from(rect.x0 == 0);
            let k1 = rw - usize::from(rect.x1 == w);
            if k1 > k0 {
                let (left, right) = (&row[j0 + k0 - 1..], &row[j0 + k0 + 1..]);
                for ((g, &r), &l) in gx[k0..k1].iter_mut().zip(right).zip(left) {
                    *g = 0.5 * (r - l);
                }
            }
            if rect.x0 == 0 {
                gx[0] = 0.5 * (row[(j0 + 1).min(sw - 1)] - row[j0]);
            }
            if rect.x1 == w && (rw > 1 || rect.x0 != 0) {
                let j = j0 + rw - 1;
                gx[rw - 1] = 0.5 * (row[j] - row[j.saturating_sub(1)]);
            }
        }
    }
}

/// `g_RGB` of a structure tensor: the chosen function of its eigenvalues, `exp(-|f|)`.
#[inline]
fn color_g(edge: ColorEdge, k: f32, j11: f32, j12: f32, j22: f32) -> f32 {
    let tr = j11 + j22;
    let det = j11 * j22 - j12 * j12;
    let f = match edge {
        // det(I + J) - 1 = trace + det (eq. 23), shifted so flat regions give g = 1.
        ColorEdge::Beltrami => tr + det,
        ColorEdge::Harris => det - k * tr * tr,
        ColorEdge::Cumani | ColorEdge::ShiTomasi => {
            let disc = ((j11 - j22) * (j11 - j22) + 4.0 * j12 * j12).sqrt();
            if edge == ColorEdge::Cumani {
                0.5 * (tr + disc)
            } else {
                0.5 * (tr - disc)
            }
        }
    };
    (-f.abs()).exp()
}

fn resize(v: &mut Vec<f32>, n: usize) {
    if v.len() != n {
        v.resize(n, 0.0);
    }
}

/// Checks an IR frame and an optional colour frame: non-empty, finite, same size.
///
/// # Errors
/// [`Error::EmptyFrame`], [`Error::NonFinite`], [`Error::Config`] (not 3 channels) or
/// [`Error::ShapeMismatch`] (colour size differs from IR size).
pub fn check_inputs(ir: FrameView<'_>, rgb: Option<ColorView<'_>>) -> Result<()> {
    ir.validate()?;
    if let Some(rgb) = rgb {
        rgb.validate()?;
        let (h, w) = ir.dim();
        let (rh, rw) = rgb.dim();
        if (rh, rw) != (h, w) {
            return Err(Error::SizeMismatch {
                what: "the colour frame",
                expected_height: h,
                expected_width: w,
                got_height: rh,
                got_width: rw,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

    /// The per-blob path (`fused_rect` on a rectangle) gives the values of the whole-frame
    /// maps there, for rectangles inside the image and on each of its borders, down to
    /// one-pixel-wide images.
    #[test]
    fn rectangles_match_the_whole_frame() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let mut state = 7u32;
        let mut next = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 8
        };
        for (h, w) in [(23, 31), (9, 1), (1, 12), (2, 2), (17, 5)] {
            let ir = Array2::from_shape_fn((h, w), |_| (next() % 256) as u8);
            let rgb = Array3::from_shape_fn((h, w, 3), |_| (next() % 256) as u8);
            let edges = EdgeIndicators::new(EdgeConfig::default())?;
            let maps = edges.compute(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))?;
            let mut scratch = EdgeScratch::default();
            let mut rects = vec![Rect::full(h, w)];
            for _ in 0..40 {
                let (ya, yb) = (next() as usize % h, next() as usize % h);
                let (xa, xb) = (next() as usize % w, next() as usize % w);
                rects.push(Rect {
                    y0: ya.min(yb),
                    y1: ya.max(yb) + 1,
                    x0: xa.min(xb),
                    x1: xa.max(xb) + 1,
                });
            }
            for r in rects {
                let mut g = vec![0.0f32; r.area()];
                edges.fused_rect(
                    FrameView::U8(ir.view()),
                    Some(ColorView::U8(rgb.view())),
                    r,
                    &mut scratch,
                    &mut g,
                );
                for y in r.y0..r.y1 {
                    for x in r.x0..r.x1 {
                        let got = g[(y - r.y0) * r.width() + x - r.x0];
                        let want = maps.g_f[(y, x)];
                        assert!(
                            (got - want).abs() <= 1e-6,
                            "{h}x{w} image, {r:?}, ({y}, {x}): {got} vs {want}"
                        );
                    }
                }
            }
        }
        Ok(())
    }
}
