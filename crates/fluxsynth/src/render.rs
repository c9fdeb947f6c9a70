//! Rendering of one frame: halos, cast shadows and objects over the static background, the
//! cloud, sensor noise, then the ground truth (labels, CDnet codes, boxes).

use ndarray::{ArrayViewMut2, ArrayViewMut3};

use super::layout::Background;
use super::scenes::{bodies, fade, in_shadow, shadow_bounds, Body, SceneSpec, HALO_REACH};
use super::shapes::Rect;
use super::{
    splitmix64, GtBox, CDNET_BACKGROUND, CDNET_BOUNDARY, CDNET_OBJECT, CDNET_SHADOW,
    RGB_NOISE_SIGMA,
};

/// Which layers to draw (the tests switch them off one at a time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Layers {
    /// Moving objects, with their halos and cast shadows.
    pub objects: bool,
    /// Cast shadows (only with `objects`).
    pub shadows: bool,
    /// The cloud shadow.
    pub cloud: bool,
}

impl Layers {
    pub const ALL: Layers = Layers {
        objects: true,
        shadows: true,
        cloud: true,
    };
}

/// Everything a frame needs; shared by the frames rendered in parallel.
pub(super) struct Renderer<'a> {
    pub spec: &'a SceneSpec,
    pub bg: &'a Background,
    /// Static column offsets of the IR sensor (fixed-pattern noise), grey levels.
    pub fpn: Vec<f32>,
    /// Length of the sequence (the IR fade's frames scale with it).
    pub n_frames: usize,
    pub height: usize,
    pub width: usize,
    pub seed: u64,
    pub layers: Layers,
}

/// Step of splitmix64's counter: consecutive counters give independent outputs.
const GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;

/// An approximately standard normal sample from one 64-bit hash: the sum of four 16-bit
/// uniforms (Irwin-Hall), scaled to unit variance; bounded by `+- 2 sqrt(3)`.
fn gauss(bits: u64) -> f32 {
    let u = |k: u32| ((bits >> (16 * k)) & 0xffff) as f32;
    // Each 16-bit uniform has mean 32767.5 and variance 65536^2 / 12; the sum of four has
    // variance 65536^2 / 3.
    (u(0) + u(1) + u(2) + u(3) - 131_070.0) * (3f32.sqrt() / 65536.0)
}

/// A pixel range `[x0, x1) x [y0, y1)`, possibly outside the frame.
#[derive(Debug, Clone, Copy)]
struct Span {
    x0: i64,
    x1: i64,
    y0: i64,
    y1: i64,
}

impl Renderer<'_> {
    fn sx(&self) -> f64 {
        self.width as f64 / super::REF_WIDTH
    }

    fn sy(&self) -> f64 {
        self.height as f64 / super::REF_HEIGHT
    }

    /// The pixels whose centres may fall in `r`.
    fn span(&self, r: Rect) -> Span {
        let (sx, sy) = (self.sx(), self.sy());
        Span {
            x0: (r.x0 * sx).floor() as i64,
            x1: (r.x1 * sx).ceil() as i64 + 1,
            y0: (r.y0 * sy).floor() as i64,
            y1: (r.y1 * sy).ceil() as i64 + 1,
        }
    }

    /// `span` clipped to the frame, as `(x0, x1, y0, y1)`.
    fn clip(&self, s: Span) -> (usize, usize, usize, usize) {
        let c = |v: i64, n: usize| v.clamp(0, n as i64) as usize;
        (
            c(s.x0, self.width),
            c(s.x1, self.width),
            c(s.y0, self.height),
            c(s.y1, self.height),
        )
    }

    /// Centre of pixel `(col, row)` in reference coordinates.
    fn centre(&self, col: i64, row: i64) -> (f64, f64) {
        (
            (col as f64 + 0.5) / self.sx(),
            (row as f64 + 0.5) / self.sy(),
        )
    }

    /// Renders frame `t` into the given planes; returns its boxes, by id.
    pub fn frame(
        &self,
        t: usize,
        mut ir: ArrayViewMut2<'_, u8>,
        mut rgb: ArrayViewMut3<'_, u8>,
        mut labels: ArrayViewMut2<'_, u32>,
        mut cdnet: ArrayViewMut2<'_, u8>,
    ) -> Vec<GtBox> {
        // Working planes are flat row-major buffers (pixel `row * w + col`), copied into
        // the output views at the end.
        let (h, w) = (self.height, self.width);
        let mut p = Planes {
            ir: self.bg.ir.clone(),
            rgb: self.bg.rgb.clone(),
            labels: vec![0u32; h * w],
        };
        let mut objects = if self.layers.objects {
            bodies(self.spec, t, self.seed)
        } else {
            Vec::new()
        };
        fade(self.spec, &mut objects, t, self.n_frames);
        for b in &objects {
            self.halo(b, &mut p.ir);
        }
        let sun = self.spec.sun.filter(|_| self.layers.shadows);
        let mut shadow = vec![false; h * w];
        if let Some(sun) = sun {
            for b in &objects {
                let (x0, x1, y0, y1) = self.clip(self.span(shadow_bounds(b, sun)));
                for row in y0..y1 {
                    for col in x0..x1 {
                        let (x, y) = self.centre(col as i64, row as i64);
                        if in_shadow(b, sun, x, y) {
                            shadow[row * w + col] = true;
                        }
                    }
                }
            }
        }
        // Farthest first: nearer objects overwrite (occlude) farther ones.
        let full: Vec<usize> = objects.iter().map(|b| self.paint(b, &mut p)).collect();
        let mut boxes: Vec<GtBox> = objects
            .iter()
            .zip(full)
            .filter_map(|(b, full)| self.gt_box(t, b, full, &p.labels))
            .collect();
        boxes.sort_by_key(|b| b.id);

        let cloud = self.spec.cloud.filter(|_| self.layers.cloud);
        let ir_key = splitmix64(splitmix64(self.seed ^ 0x1a5e_u64) ^ splitmix64(t as u64));
        let rgb_key = splitmix64(splitmix64(self.seed ^ 0x00c0_10e5_u64) ^ splitmix64(t as u64));
        let dark = sun.map_or([1.0; 3], |s| s.dark.map(|d| d as f32));
        let (sx, sy) = (self.sx(), self.sy());
        let sigma_ir = self.spec.sensor.noise as f32;
        let sigma_rgb = RGB_NOISE_SIGMA as f32;
        let mut out_ir = vec![0u8; h * w];
        let mut out_rgb = vec![0u8; h * w * 3];
        let mut out_cdnet = vec![CDNET_BACKGROUND; h * w];
        for row in 0..h {
            let y = (row as f64 + 0.5) / sy;
            for col in 0..w {
                let i = row * w + col;
                let idx = i as u64;
                let n = gauss(splitmix64(ir_key.wrapping_add(idx.wrapping_mul(GAMMA))));
                let v = p.ir[i] + self.fpn[col] + sigma_ir * n;
                out_ir[i] = v.round().clamp(0.0, 255.0) as u8;

                let object = p.labels[i] != 0;
                let shadowed = !object && shadow[i];
                let light = match cloud {
                    Some(c) => c.light((col as f64 + 0.5) / sx, y, t as f64) as f32,
                    None => 1.0,
                };
                for (ch, &d) in dark.iter().enumerate() {
                    let counter = idx * 3 + ch as u64;
                    let n = gauss(splitmix64(
                        rgb_key.wrapping_add(counter.wrapping_mul(GAMMA)),
                    ));
                    let s = if shadowed { d } else { 1.0 };
                    let v = p.rgb[3 * i + ch] * s * light + sigma_rgb * n;
                    out_rgb[3 * i + ch] = v.round().clamp(0.0, 255.0) as u8;
                }
                if object {
                    out_cdnet[i] = CDNET_OBJECT;
                } else if shadowed {
                    out_cdnet[i] = CDNET_SHADOW;
                }
            }
        }
        boundary_band(&p.labels, h, w, &mut out_cdnet);
        copy_into(ir.iter_mut(), &out_ir);
        copy_into(rgb.iter_mut(), &out_rgb);
        copy_into(labels.iter_mut(), &p.labels);
        copy_into(cdnet.iter_mut(), &out_cdnet);
        boxes
    }

    /// Darkens (for a warm object; brightens for a cold one) the background next to the
    /// outline: `halo * (1 - d / HALO_REACH)^2` at distance `d`.
    fn halo(&self, b: &Body, ir: &mut [f32]) {
        if b.halo == 0.0 {
            return;
        }
        let (x0, x1, y0, y1) = self.clip(self.span(b.bounds.expand(HALO_REACH)));
        for row in y0..y1 {
            for col in x0..x1 {
                let (x, y) = self.centre(col as i64, row as i64);
                let d = b.sdf(x, y);
                if d > 0.0 && d < HALO_REACH {
                    let f = 1.0 - d / HALO_REACH;
                    ir[row * self.width + col] -= (b.halo * f * f) as f32;
                }
            }
        }
    }

    /// Paints a body over the frame; returns its whole silhouette's pixel count, the part
    /// outside the frame included (the denominator of the visibility).
    fn paint(&self, b: &Body, p: &mut Planes) -> usize {
        let s = self.span(b.bounds);
        let mut full = 0;
        for row in s.y0..s.y1 {
            for col in s.x0..s.x1 {
                let (x, y) = self.centre(col, row);
                let Some(part) = b.part_at(x, y) else {
                    continue;
                };
                full += 1;
                let (Ok(r), Ok(c)) = (usize::try_from(row), usize::try_from(col)) else {
                    continue;
                };
                if r >= self.height || c >= self.width {
                    continue;
                }
                let i = r * self.width + c;
                p.labels[i] = b.id;
                p.ir[i] = (b.base_ir + part.ir) as f32;
                for (ch, &v) in part.rgb.iter().enumerate() {
                    p.rgb[3 * i + ch] = v as f32;
                }
            }
        }
        full
    }

    /// The box of the body's visible pixels, if any.
    fn gt_box(&self, frame: usize, b: &Body, full: usize, labels: &[u32]) -> Option<GtBox> {
        let (x0, x1, y0, y1) = self.clip(self.span(b.bounds));
        let (mut cx0, mut cx1, mut cy0, mut cy1) = (usize::MAX, 0, usize::MAX, 0);
        let mut visible = 0usize;
        for row in y0..y1 {
            for col in x0..x1 {
                if labels[row * self.width + col] == b.id {
                    visible += 1;
                    cx0 = cx0.min(col);
                    cx1 = cx1.max(col);
                    cy0 = cy0.min(row);
                    cy1 = cy1.max(row);
                }
            }
        }
        (visible > 0).then(|| GtBox {
            frame,
            id: b.id,
            x: cx0,
            y: cy0,
            w: cx1 - cx0 + 1,
            h: cy1 - cy0 + 1,
            class: b.class,
            visibility: (visible as f64 / full.max(visible) as f64) as f32,
        })
    }
}

/// The planes objects are painted into, row-major.
struct Planes {
    ir: Vec<f32>,
    rgb: Vec<f32>,
    labels: Vec<u32>,
}

/// Copies `src` into a view's elements in logical (row-major) order.
fn copy_into<'a, T: Copy + 'a>(dst: impl Iterator<Item = &'a mut T>, src: &[T]) {
    for (d, &s) in dst.zip(src) {
        *d = s;
    }
}

/// Marks with [`CDNET_BOUNDARY`] every pixel that has a 4-neighbour on the other side of
/// the object / non-object boundary: one pixel on each side of every outline.
fn boundary_band(labels: &[u32], h: usize, w: usize, cdnet: &mut [u8]) {
    let fg = |i: usize| labels[i] != 0;
    for row in 0..h {
        for col in 0..w {
            let i = row * w + col;
            let me = fg(i);
            let differs = (row > 0 && fg(i - w) != me)
                || (row + 1 < h && fg(i + w) != me)
                || (col > 0 && fg(i - 1) != me)
                || (col + 1 < w && fg(i + 1) != me);
            if differs {
                cdnet[i] = CDNET_BOUNDARY;
            }
        }
    }
}
