//! Level-set geodesic active contours (Section III-A): the exact signed distance, one
//! explicit update of eq. 15, and the narrow-band solver that evolves one motion blob.
//!
//! # The model
//!
//! A contour is the zero level set of a function `phi` on the pixel grid; by the sign
//! convention (docs/design.md) `phi < 0` inside the object and `> 0` outside. The geodesic
//! active contour moves it along its normal, slowed down by the edge stopping function
//! `g` (about 0 on strong edges, 1 on flat image, see [`crate::edges`]):
//!
//! ```text
//! d(phi)/dt = g (c + K) |grad phi| + grad g . grad phi                        (eq. 15)
//! K         = div(grad phi / |grad phi|)                                      (eq. 16)
//!           = (phi_xx phi_y^2 - 2 phi_x phi_y phi_xy + phi_yy phi_x^2) / |grad phi|^3
//! ```
//!
//! The constant speed `c > 0` moves the contour inwards, the curvature term `g K |grad phi|`
//! smooths it, and the advection term `grad g . grad phi` pulls it into the valleys of `g`,
//! where it stops. The discretisation ([`levelset_step`]):
//!
//! * propagation `g c |grad phi|`, a front moving along its inward normal at speed `g c`:
//!   Osher–Sethian upwinding, `|grad phi|^2 = min(D-x, 0)^2 + max(D+x, 0)^2 + (same in y)`;
//! * curvature: central differences, `K` clipped to `[-1, 1]` per pixel (the tightest bend
//!   a pixel grid resolves);
//! * advection: upwinded along `-grad g` (`D-` where the component of `grad g` is negative,
//!   `D+` otherwise);
//! * outside the grid every difference replicates the edge values.
//!
//! # The solver
//!
//! [`ContourSolver`] evolves one blob's mask on its bounding box plus a margin:
//!
//! 1. `phi` starts as the signed distance of the mask ([`signed_distance`]: outside, the
//!    distance to the nearest inside pixel minus 1/2; inside, minus the distance to the
//!    nearest outside pixel minus 1/2, so the zero level lies on the pixel edges).
//! 2. Explicit steps of eq. 15 with `dt = cfl / max(g c + |grad g|_1)`, also bounded by the
//!    curvature term's stability limit, update only the narrow band `|phi| <= band`.
//! 3. Before the front can leave the band, `phi` is reinitialised to the signed distance of
//!    its sign (keeping the sub-pixel position of the front) and the band is rebuilt.
//! 4. The evolution stops when the zero level set changes by at most `convergence` of the
//!    contour over two reinitialisations in a row, or at `max_iterations`.
//!
//! The exact distance transform and the banded one of the reinitialisations are in
//! `distance`, the ghost-bordered grids in `grid`, the tuned loops in `kernels`.

mod distance;
mod grid;
mod kernels;

use ndarray::{Array2, ArrayView2, ArrayViewMut2};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::morphology::check_shape;
pub use distance::EdtScratch;
use distance::{signed_distance_near, signed_distance_slice, NearScratch, OutLayout};
use grid::{replicate_border, Padded, Span, Speed, RUN_GAP};
use kernels::{rates_row, step_band};

/// Parameters of the contour evolution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContourConfig {
    /// c: constant inward speed of eq. 15, pixels per unit time where `g = 1` (> 0).
    pub c: f32,
    /// Iteration cap of one blob's evolution.
    pub max_iterations: usize,
    /// Half-width of the narrow band, pixels (>= 2): only pixels with `|phi| <= band`
    /// are updated; the band is rebuilt at every reinitialisation.
    pub band: f32,
    /// Courant number of the time step (0, 1]: `dt = cfl / max(g c + |grad g|_1)`, also
    /// bounded by the curvature term's stability limit `(1/3) / max g`.
    pub cfl: f32,
    /// Pixels added around a blob's bounding box to form the grid it evolves on.
    pub margin: usize,
    /// Convergence: the zero level set counts as stopped when, over two reinitialisation
    /// intervals in a row, at most this fraction of the contour's pixels changed side.
    pub convergence: f32,
}

impl Default for ContourConfig {
    fn default() -> Self {
        ContourConfig {
            c: 1.0,
            // About 37 units of evolution time at the usual time step (1/3 where g
            // reaches 1 and |grad g| is 1/2): enough to cross a motion blob's margin and
            // settle, short of eating through the weak edges of large uniform vehicles.
            max_iterations: 110,
            band: 3.0,
            cfl: 0.5,
            margin: 3,
            convergence: 0.05,
        }
    }
}

impl ContourConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        if !(self.c.is_finite() && self.c > 0.0 && self.c <= 10.0) {
            return Err(Error::Config(format!(
                "c must be in (0, 10] (it moves the contour inwards), got {}",
                self.c
            )));
        }
        if self.max_iterations == 0 || self.max_iterations > 100_000 {
            return Err(Error::Config(format!(
                "max_iterations must be in 1..=100000, got {}",
                self.max_iterations
            )));
        }
        if !(self.band.is_finite() && (2.0..=50.0).contains(&self.band)) {
            return Err(Error::Config(format!(
                "band must be in [2, 50] pixels, got {}",
                self.band
            )));
        }
        if !(self.cfl.is_finite() && self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(Error::Config(format!(
                "cfl must be in (0, 1], got {}",
                self.cfl
            )));
        }
        if self.margin > 1000 {
            return Err(Error::Config(format!(
                "margin must be at most 1000 pixels, got {}",
                self.margin
            )));
        }
        if !(self.convergence.is_finite() && (0.0..1.0).contains(&self.convergence)) {
            return Err(Error::Config(format!(
                "convergence must be in [0, 1), got {}",
                self.convergence
            )));
        }
        Ok(())
    }
}

/// Largest `dt * max g` of the curvature term. It is mean-curvature motion, a diffusion
/// along the contour only: linearised at `|grad phi| = 1`, the symbol of its stencils
/// (second differences, 4-point cross derivative) is at most 4, so explicit steps are
/// stable to `0.5 / g`, where the isotropic Laplacian's bound `0.25 / g` would halve the
/// step. Together with the upwind propagation term a circle on `g = 1` follows its
/// analytic radius up to about `0.35 / g` (the test `circle_shrinks_at_speed_c_plus_curvature`),
/// hence 1/3.
const CURVATURE_STABILITY: f32 = 1.0 / 3.0;
/// A row-major slice of `a`: the view's own memory, or a copy in `buf`.
fn row_major<'a, 'v: 'a, T: Copy>(a: ArrayView2<'v, T>, buf: &'a mut Vec<T>) -> &'a [T] {
    match a.to_slice() {
        Some(s) => s,
        None => {
            buf.clear();
            buf.extend(a.iter().copied());
            buf
        }
    }
}

/// Exact signed distance of a mask (true inside), written into `phi`: outside, the
/// distance from the pixel's centre to the nearest mask pixel's centre minus 0.5; inside,
/// minus (the distance to the nearest non-mask pixel's centre minus 0.5). So the zero level
/// lies on the pixel edges between the two sets, and `phi < 0` inside. A distance to an
/// empty set counts as `width + height`.
///
/// ```rust
/// use fluxcore::levelset::{signed_distance, EdtScratch};
/// use ndarray::Array2;
///
/// // A 3 x 3 square in a 7 x 7 grid.
/// let mask = Array2::from_shape_fn((7, 7), |(y, x)| (2..5).contains(&y) && (2..5).contains(&x));
/// let mut phi = Array2::zeros((7, 7));
/// signed_distance(mask.view(), phi.view_mut(), &mut EdtScratch::default())?;
/// assert_eq!(phi[[3, 3]], -1.5); // the centre, 2 pixels from the outside
/// assert_eq!(phi[[3, 0]], 1.5); // 2 pixels left of the square
/// assert!(signed_distance(mask.view(), Array2::zeros((7, 6)).view_mut(), &mut EdtScratch::default()).is_err());
/// # Ok::<(), fluxcore::Error>(())
/// ```
///
/// # Errors
/// [`Error::ArrayShape`] when `phi` differs in shape from `mask`.
pub fn signed_distance(
    mask: ArrayView2<'_, bool>,
    mut phi: ArrayViewMut2<'_, f32>,
    s: &mut EdtScratch,
) -> Result<()> {
    check_shape("phi", mask.dim(), phi.dim())?;
    let (h, w) = mask.dim();
    let mut mask_buf = std::mem::take(&mut s.mask_tmp);
    let m = row_major(mask, &mut mask_buf);
    match phi.as_slice_mut() {
        Some(p) => signed_distance_slice(m, w, h, p, s),
        None => {
            let mut p = std::mem::take(&mut s.phi_tmp);
            p.clear();
            p.resize(w * h, 0.0);
            signed_distance_slice(m, w, h, &mut p, s);
            phi.iter_mut().zip(&p).for_each(|(d, &v)| *d = v);
            s.phi_tmp = p;
        }
    }
    s.mask_tmp = mask_buf;
    Ok(())
}

/// One explicit update of eq. 15 on the whole grid: returns `phi + dt * d(phi)/dt`. The
/// reference for the narrow-band solver, which applies the same per-pixel rate to its band
/// only.
///
/// # Errors
/// [`Error::EmptyFrame`] for an empty grid, [`Error::ArrayShape`] when `g` differs in shape
/// from `phi`, [`Error::Config`] when `c` or `dt` is not finite.
pub fn levelset_step(
    phi: ArrayView2<'_, f32>,
    g: ArrayView2<'_, f32>,
    c: f32,
    dt: f32,
) -> Result<Array2<f32>> {
    let (height, width) = phi.dim();
    if width == 0 || height == 0 {
        return Err(Error::EmptyFrame { height, width });
    }
    check_shape("g", phi.dim(), g.dim())?;
    if !(c.is_finite() && dt.is_finite()) {
        return Err(Error::Config(format!(
            "c and dt must be finite, got {c} and {dt}"
        )));
    }
    let (mut phi_buf, mut g_buf) = (Vec::new(), Vec::new());
    let (phi, g) = (row_major(phi, &mut phi_buf), row_major(g, &mut g_buf));
    let mut sp = Speed::default();
    sp.load(g, width, height);
    let mut p = Padded::default();
    p.load(phi, width, height);
    let mut out = Array2::zeros((height, width));
    let mut row = vec![0.0f32; width];
    for (y, mut out_row) in out.rows_mut().into_iter().enumerate() {
        let start = p.at(y, 0);
        let (pd, st) = (&p.data, p.stride());
        let (gd, gx, gy) = (&sp.g.data, &sp.gx.data, &sp.gy.data);
        if c >= 0.0 {
            rates_row::<true>(pd, gd, gx, gy, st, start, c, dt, &mut row);
        } else {
            rates_row::<false>(pd, gd, gx, gy, st, start, c, dt, &mut row);
        }
        let src = &phi[y * width..(y + 1) * width];
        for ((o, &v), d) in out_row.iter_mut().zip(src).zip(&row) {
            *o = v + d;
        }
    }
    Ok(out)
}

/// What one blob's evolution did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContourStats {
    /// Iterations run.
    pub iterations: usize,
    /// Whether the zero level set stopped moving before the iteration cap.
    pub converged: bool,
    /// The time step used.
    pub dt: f32,
    /// Reinitialisations of the signed distance (one per convergence check).
    pub reinitialisations: usize,
}

/// Narrow-band solver of eq. 15 on one small grid (a blob's bounding box plus margin); all
/// buffers are reused from call to call.
#[derive(Debug, Default, Clone)]
pub struct ContourSolver {
    phi: Padded,
    speed: Speed,
    delta: Vec<f32>,
    spans: Vec<Span>,
    runs: Vec<Span>,
    band_weight: Vec<f32>,
    inside: Vec<bool>,
    front: Vec<(u32, f32)>,
    near: NearScratch,
}

impl ContourSolver {
    /// Evolves the contour of `init` (a `width x height` mask, true inside) on the edge
    /// stopping function `g` until the zero level set stops moving or the iteration cap;
    /// writes the final inside (`phi < 0`) into `out`.
    pub fn evolve(
        &mut self,
        g: &[f32],
        width: usize,
        height: usize,
        init: &[bool],
        cfg: &ContourConfig,
        out: &mut [bool],
    ) -> ContourStats {
        let n = width * height;
        if n == 0 {
            return ContourStats::default();
        }
        self.speed.load(g, width, height);
        let c = cfg.c;
        let mut speed_max = 0.0f32;
        let mut g_max = 0.0f32;
        let st = width + 2;
        for y in 0..height {
            for x in 0..width {
                let i = (y + 1) * st + x + 1;
                let gi = self.speed.g.data[i];
                speed_max = speed_max
                    .max(gi * c + self.speed.gx.data[i].abs() + self.speed.gy.data[i].abs());
                g_max = g_max.max(gi);
            }
        }
        let mut dt = cfg.cfl / speed_max.max(1e-6);
        if g_max > 0.0 {
            dt = dt.min(CURVATURE_STABILITY / g_max);
        }
        self.inside.clear();
        self.inside.extend_from_slice(init);
        // The start: the signed distance, exact on the band and its stencil's reach, as
        // every reinitialisation makes it (beyond, only the sign matters).
        self.phi.reshape(width, height);
        let st = self.phi.stride();
        signed_distance_near(
            &self.inside,
            width,
            height,
            cfg.band.ceil() as usize + 2,
            &mut self.phi.data,
            OutLayout {
                start: st + 1,
                stride: st,
            },
            &mut self.near,
        );
        replicate_border(&mut self.phi);
        self.rebuild_band(cfg.band);
        let mut stats = ContourStats {
            dt,
            ..ContourStats::default()
        };
        let mut quiet = 0;
        // Reinitialise before the front can leave the band: the largest change of phi in an
        // iteration bounds how far the zero level moved; rebuild once their sum reaches
        // `band - 1` (the band keeps a pixel of slack for the differences' stencil).
        let slack = cfg.band - 1.0;
        while stats.iterations < cfg.max_iterations {
            let mut moved = 0.0f32;
            while moved < slack && stats.iterations < cfg.max_iterations {
                let step_max = self.iterate(c, dt);
                stats.iterations += 1;
                moved += step_max;
                if step_max < 1e-4 {
                    // Nothing moves any more (g ~ 0 along the whole front).
                    break;
                }
            }
            let (changed, contour) = self.reinitialise(width, height, cfg.band);
            stats.reinitialisations += 1;
            if contour == 0 {
                // The contour vanished (or fills the grid): nothing left to move.
                stats.converged = true;
                break;
            }
            if changed as f32 <= cfg.convergence * contour as f32 {
                quiet += 1;
                if quiet >= 2 {
                    stats.converged = true;
                    break;
                }
            } else {
                quiet = 0;
            }
        }
        for y in 0..height {
            for x in 0..width {
                out[y * width + x] = self.phi.data[(y + 1) * st + x + 1] < 0.0;
            }
        }
        stats
    }

    /// One explicit step on the band; returns the largest |change| of phi.
    fn iterate(&mut self, c: f32, dt: f32) -> f32 {
        replicate_border(&mut self.phi);
        self.delta.resize(self.phi.data.len(), 0.0);
        let st = self.phi.stride();
        step_band(
            &mut self.phi.data,
            &self.speed,
            st,
            &self.runs,
            &self.band_weight,
            &mut self.delta,
            c,
            dt,
        )
    }

    /// Rebuilds `phi` as a signed distance of its sign, keeping the sub-pixel position of
    /// the front (pixels next to a sign change keep `phi / |grad phi|`). Returns the pixels
    /// that changed side since the last reinitialisation and the contour's length in
    /// pixels (inside pixels with an outside 4-neighbour).
    fn reinitialise(&mut self, width: usize, height: usize, band: f32) -> (usize, usize) {
        replicate_border(&mut self.phi);
        let st = self.phi.stride();
        let phi = &self.phi.data;
        let mut changed = 0;
        // Pixels that changed side, and the front: pixels with a 4-neighbour on the other
        // side, with their first-order distance to the interface. The ghosts replicate the
        // edges, so no sign change is seen across the grid's border.
        self.front.clear();
        let mut contour = 0;
        // Only band pixels move, so only they can change side or border a sign change.
        for sp in &self.spans {
            let (start, len) = (sp.start as usize, sp.len as usize);
            let (y, x0) = (start / st - 1, start % st - 1);
            let inside = &mut self.inside[y * width + x0..y * width + x0 + len];
            for (k, was) in inside.iter_mut().enumerate() {
                let i = start + k;
                let p = phi[i];
                let s = p < 0.0;
                changed += usize::from(s != *was);
                *was = s;
                let (pl, pr, pu, pd) = (phi[i - 1], phi[i + 1], phi[i - st], phi[i + st]);
                // `|`, not `||`: no branch per neighbour.
                if ((pl < 0.0) != s) | ((pr < 0.0) != s) | ((pu < 0.0) != s) | ((pd < 0.0) != s) {
                    contour += usize::from(s);
                    let gx = 0.5 * (pr - pl);
                    let gy = 0.5 * (pd - pu);
                    let norm = (gx * gx + gy * gy).sqrt().max(1e-3);
                    self.front.push((i as u32, (p / norm).clamp(-1.0, 1.0)));
                }
            }
        }
        let reach = band.ceil() as usize + 2;
        signed_distance_near(
            &self.inside,
            width,
            height,
            reach,
            &mut self.phi.data,
            OutLayout {
                start: st + 1,
                stride: st,
            },
            &mut self.near,
        );
        for &(i, d) in &self.front {
            let i = i as usize;
            // Keep the sign consistent with the mask: a value exactly 0 stays outside.
            self.phi.data[i] = if self.phi.data[i] < 0.0 {
                d.min(-1e-4)
            } else {
                d.max(0.0)
            };
        }
        self.rebuild_band(band);
        (changed, contour)
    }

    fn rebuild_band(&mut self, band: f32) {
        // One span per row, from its first to its last band pixel: the pixels between (deep
        // inside or outside, where phi is flat at the reinitialisation's cap) do not move,
        // and long spans vectorise far better than many short ones.
        self.spans.clear();
        self.runs.clear();
        self.band_weight.clear();
        self.band_weight.resize(self.phi.data.len(), 0.0);
        let (w, h, st) = (self.phi.width, self.phi.height, self.phi.stride());
        for y in 0..h {
            let row = (y + 1) * st + 1;
            let vals = &self.phi.data[row..row + w];
            let first = vals.iter().position(|p| p.abs() <= band);
            let last = vals.iter().rposition(|p| p.abs() <= band);
            if let (Some(a), Some(b)) = (first, last) {
                let span = Span {
                    start: (row + a) as u32,
                    len: (b + 1 - a) as u32,
                };
                self.spans.push(span);
                self.band_weight[row + a..row + b + 1].fill(1.0);
                match self.runs.last_mut() {
                    Some(run) if span.start <= run.start + run.len + RUN_GAP => {
                        run.len = span.start + span.len - run.start;
                    }
                    _ => self.runs.push(span),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
