//! Level-set geodesic active contours (Section III-A): the exact signed distance, one
//! explicit update of eq. 15, and the narrow-band solver that evolves one motion blob.
//!
//! Sign convention (ARCHITECTURE.md): `phi < 0` inside the object, `> 0` outside, and the
//! constant speed `c > 0` moves the contour inwards. Eq. 15,
//! `d(phi)/dt = g (c + K) |grad phi| + grad g . grad phi`, is discretised with
//! Osher–Sethian upwinding for the propagation term `g c |grad phi|` (a front moving along
//! its inward normal at speed `g c`), upwinding along `-grad g` for the advection term
//! `grad g . grad phi`, and central differences for the curvature term `g K |grad phi|`
//! (eq. 16; `K` is clipped to `[-1, 1]` per pixel, the tightest bend a pixel grid resolves).
//! All differences replicate the edge values outside the grid.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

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
    /// bounded by the curvature term's stability limit `0.25 / max g`.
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
            max_iterations: 150,
            band: 3.0,
            cfl: 0.5,
            margin: 3,
            convergence: 0.02,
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

/// Squared-distance value standing for "no pixel of the set" (finite, so no inf - inf).
const FAR: f32 = 1.0e20;

/// Scratch of the exact Euclidean distance transform.
#[derive(Debug, Default, Clone)]
pub struct EdtScratch {
    d_in: Vec<f32>,
    d_out: Vec<f32>,
    f: Vec<f32>,
    d: Vec<f32>,
    v: Vec<usize>,
    z: Vec<f32>,
}

/// 1-D squared distance transform of the sampled function `f` (Felzenszwalb &
/// Huttenlocher, "Distance Transforms of Sampled Functions", 2012: the lower envelope of
/// the parabolas `(x - q)^2 + f(q)`), written into `d`.
fn edt_1d(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f32;
        let mut s;
        loop {
            let p = v[k];
            s = (fq - (f[p] + (p * p) as f32)) / (2.0 * (q as f32 - p as f32));
            // z[0] = -inf, so k never passes below 0.
            if s <= z[k] && k > 0 {
                k -= 1;
            } else {
                break;
            }
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f32::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f32 - p as f32;
        *dq = (dx * dx + f[p]).min(FAR);
    }
}

/// Squared Euclidean distance from every pixel to the nearest pixel where `member` is true
/// (`FAR` where there is none).
fn edt_squared(
    member: impl Fn(usize) -> bool,
    width: usize,
    height: usize,
    out: &mut [f32],
    s: &mut EdtScratch,
) {
    let n = width.max(height);
    s.f.resize(n, 0.0);
    s.d.resize(n, 0.0);
    s.v.resize(n + 1, 0);
    s.z.resize(n + 2, 0.0);
    // Columns first.
    for x in 0..width {
        for y in 0..height {
            s.f[y] = if member(y * width + x) { 0.0 } else { FAR };
        }
        edt_1d(&s.f[..height], &mut s.d[..height], &mut s.v, &mut s.z);
        for y in 0..height {
            out[y * width + x] = s.d[y];
        }
    }
    // Then rows.
    for y in 0..height {
        let row = &mut out[y * width..(y + 1) * width];
        s.f[..width].copy_from_slice(row);
        edt_1d(&s.f[..width], &mut s.d[..width], &mut s.v, &mut s.z);
        row.copy_from_slice(&s.d[..width]);
    }
}

/// Exact signed distance of a mask, written into `phi` (`width * height` values): outside,
/// the distance from the pixel's centre to the nearest mask pixel's centre minus 0.5;
/// inside, minus (the distance to the nearest non-mask pixel's centre minus 0.5). So the
/// zero level lies on the pixel edges between the two sets, and `phi < 0` inside. A
/// distance to an empty set counts as `width + height`.
pub fn signed_distance(
    mask: &[bool],
    width: usize,
    height: usize,
    phi: &mut [f32],
    s: &mut EdtScratch,
) {
    let n = width * height;
    let mut d_in = std::mem::take(&mut s.d_in);
    let mut d_out = std::mem::take(&mut s.d_out);
    d_in.resize(n, 0.0);
    d_out.resize(n, 0.0);
    edt_squared(|i| mask[i], width, height, &mut d_in, s);
    edt_squared(|i| !mask[i], width, height, &mut d_out, s);
    let none = (width + height) as f32;
    let dist = |d2: f32| if d2 >= FAR * 0.5 { none } else { d2.sqrt() };
    for i in 0..n {
        phi[i] = if mask[i] {
            -(dist(d_out[i]) - 0.5)
        } else {
            dist(d_in[i]) - 0.5
        };
    }
    s.d_in = d_in;
    s.d_out = d_out;
}

/// Central differences of `g` with replicated edges: `(gx, gy)`.
pub fn central_gradient(g: &[f32], width: usize, height: usize, gx: &mut [f32], gy: &mut [f32]) {
    for y in 0..height {
        let up = y.saturating_sub(1) * width;
        let down = (y + 1).min(height - 1) * width;
        let mid = y * width;
        for x in 0..width {
            let left = x.saturating_sub(1);
            let right = (x + 1).min(width - 1);
            gx[mid + x] = 0.5 * (g[mid + right] - g[mid + left]);
            gy[mid + x] = 0.5 * (g[down + x] - g[up + x]);
        }
    }
}

/// The rate `d(phi)/dt` of eq. 15 at pixel `(y, x)` (see the module docs for the scheme).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rate(
    phi: &[f32],
    g: &[f32],
    gx: &[f32],
    gy: &[f32],
    width: usize,
    height: usize,
    y: usize,
    x: usize,
    c: f32,
) -> f32 {
    let i = y * width + x;
    let xl = if x > 0 { i - 1 } else { i };
    let xr = if x + 1 < width { i + 1 } else { i };
    let yu = if y > 0 { i - width } else { i };
    let yd = if y + 1 < height { i + width } else { i };
    let p = phi[i];
    let (pl, pr, pu, pd) = (phi[xl], phi[xr], phi[yu], phi[yd]);
    let dmx = p - pl;
    let dpx = pr - p;
    let dmy = p - pu;
    let dpy = pd - p;
    let gi = g[i];
    // Propagation: phi_t + F |grad phi| = 0 with F = -g c.
    let f = -gi * c;
    let prop = if f > 0.0 {
        let a = dmx.max(0.0);
        let b = dpx.min(0.0);
        let cc = dmy.max(0.0);
        let d = dpy.min(0.0);
        -f * (a * a + b * b + cc * cc + d * d).sqrt()
    } else {
        let a = dmx.min(0.0);
        let b = dpx.max(0.0);
        let cc = dmy.min(0.0);
        let d = dpy.max(0.0);
        -f * (a * a + b * b + cc * cc + d * d).sqrt()
    };
    // Curvature (eq. 16), central differences.
    let phx = 0.5 * (pr - pl);
    let phy = 0.5 * (pd - pu);
    let phxx = pr - 2.0 * p + pl;
    let phyy = pd - 2.0 * p + pu;
    // Diagonal neighbours, replicated at the edges like the others.
    let ydr = if y + 1 < height { width } else { 0 };
    let yur = if y > 0 { width } else { 0 };
    let xrr = usize::from(x + 1 < width);
    let xlr = usize::from(x > 0);
    let phxy =
        0.25 * (phi[i + ydr + xrr] - phi[i + ydr - xlr] - phi[i - yur + xrr] + phi[i - yur - xlr]);
    let grad2 = phx * phx + phy * phy;
    let num = phxx * phy * phy - 2.0 * phx * phy * phxy + phyy * phx * phx;
    let den = (grad2 + 1e-6) * (grad2 + 1e-6).sqrt();
    let k = (num / den).clamp(-1.0, 1.0);
    let curv = gi * k * grad2.sqrt();
    // Advection grad g . grad phi, upwinded along V = -grad g.
    let gxi = gx[i];
    let gyi = gy[i];
    let adv = gxi * if gxi < 0.0 { dmx } else { dpx } + gyi * if gyi < 0.0 { dmy } else { dpy };
    prop + curv + adv
}

/// One explicit update of eq. 15 on the whole grid: returns `phi + dt * d(phi)/dt` (row-major,
/// `width * height` values). The reference for the narrow-band solver, which applies the
/// same per-pixel rate to its band only.
///
/// # Errors
/// [`Error::Config`] when the sizes disagree or `c`/`dt` are not finite.
pub fn levelset_step(
    phi: &[f32],
    g: &[f32],
    width: usize,
    height: usize,
    c: f32,
    dt: f32,
) -> Result<Vec<f32>> {
    let n = width * height;
    if phi.len() != n || g.len() != n || n == 0 {
        return Err(Error::Config(format!(
            "phi ({} values) and g ({} values) must both hold {height}x{width} > 0 values",
            phi.len(),
            g.len()
        )));
    }
    if !(c.is_finite() && dt.is_finite()) {
        return Err(Error::Config(format!(
            "c and dt must be finite, got {c} and {dt}"
        )));
    }
    let mut gx = vec![0.0; n];
    let mut gy = vec![0.0; n];
    central_gradient(g, width, height, &mut gx, &mut gy);
    let mut out = vec![0.0; n];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            out[i] = phi[i] + dt * rate(phi, g, &gx, &gy, width, height, y, x, c);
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
}

/// Narrow-band solver of eq. 15 on one small grid (a blob's bounding box plus margin); all
/// buffers are reused from call to call.
#[derive(Debug, Default, Clone)]
pub struct ContourSolver {
    phi: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    delta: Vec<f32>,
    band: Vec<u32>,
    inside: Vec<bool>,
    edt: EdtScratch,
}

impl ContourSolver {
    /// The level-set function after the last [`evolve`](ContourSolver::evolve).
    pub fn phi(&self) -> &[f32] {
        &self.phi
    }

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
        self.phi.resize(n, 0.0);
        self.gx.resize(n, 0.0);
        self.gy.resize(n, 0.0);
        central_gradient(g, width, height, &mut self.gx, &mut self.gy);
        let c = cfg.c;
        let mut speed_max = 0.0f32;
        let mut g_max = 0.0f32;
        for i in 0..n {
            speed_max = speed_max.max(g[i] * c + self.gx[i].abs() + self.gy[i].abs());
            g_max = g_max.max(g[i]);
        }
        let mut dt = cfg.cfl / speed_max.max(1e-6);
        if g_max > 0.0 {
            dt = dt.min(0.25 / g_max);
        }
        // Reinitialise before the front can leave the band: it moves at most
        // dt * (speed_max + g_max) per iteration (propagation, advection, curvature <= g).
        let per_iter = dt * (speed_max + g_max);
        let reinit_every = (((cfg.band - 1.0) / per_iter.max(1e-6)).floor() as usize).clamp(1, 50);

        self.inside.clear();
        self.inside.extend_from_slice(init);
        signed_distance(&self.inside, width, height, &mut self.phi, &mut self.edt);
        self.rebuild_band(cfg.band);
        let mut stats = ContourStats {
            dt,
            ..ContourStats::default()
        };
        let mut quiet = 0;
        while stats.iterations < cfg.max_iterations {
            for _ in 0..reinit_every.min(cfg.max_iterations - stats.iterations) {
                self.delta.resize(self.band.len(), 0.0);
                for (d, &i) in self.delta.iter_mut().zip(&self.band) {
                    let i = i as usize;
                    *d = dt
                        * rate(
                            &self.phi,
                            g,
                            &self.gx,
                            &self.gy,
                            width,
                            height,
                            i / width,
                            i % width,
                            c,
                        );
                }
                for (d, &i) in self.delta.iter().zip(&self.band) {
                    self.phi[i as usize] += d;
                }
                stats.iterations += 1;
            }
            let (changed, contour) = self.reinitialise(width, height, cfg.band);
            if changed as f32 <= cfg.convergence * contour.max(1) as f32 {
                quiet += 1;
                if quiet >= 2 {
                    stats.converged = true;
                    break;
                }
            } else {
                quiet = 0;
            }
            if contour == 0 {
                // The contour vanished (or fills the grid): nothing left to move.
                stats.converged = true;
                break;
            }
        }
        for (o, &p) in out.iter_mut().zip(&self.phi) {
            *o = p < 0.0;
        }
        stats
    }

    /// Rebuilds `phi` as a signed distance of its sign, keeping the sub-pixel position of
    /// the front (pixels next to a sign change keep `phi / |grad phi|`). Returns the pixels
    /// that changed side since the last reinitialisation and the contour's length in
    /// pixels (inside pixels with an outside 4-neighbour).
    fn reinitialise(&mut self, width: usize, height: usize, band: f32) -> (usize, usize) {
        let n = width * height;
        let mut changed = 0;
        for i in 0..n {
            let now = self.phi[i] < 0.0;
            if now != self.inside[i] {
                changed += 1;
                self.inside[i] = now;
            }
        }
        // Front pixels and their first-order distance to the interface.
        self.delta.clear();
        self.band.clear();
        let mut contour = 0;
        for y in 0..height {
            for x in 0..width {
                let i = y * width + x;
                let s = self.inside[i];
                let nb = [
                    (x > 0).then(|| i - 1),
                    (x + 1 < width).then(|| i + 1),
                    (y > 0).then(|| i - width),
                    (y + 1 < height).then(|| i + width),
                ];
                if nb.iter().flatten().any(|&j| self.inside[j] != s) {
                    if s {
                        contour += 1;
                    }
                    let p = self.phi[i];
                    let pl = self.phi[nb[0].unwrap_or(i)];
                    let pr = self.phi[nb[1].unwrap_or(i)];
                    let pu = self.phi[nb[2].unwrap_or(i)];
                    let pd = self.phi[nb[3].unwrap_or(i)];
                    let gx = 0.5 * (pr - pl);
                    let gy = 0.5 * (pd - pu);
                    let norm = (gx * gx + gy * gy).sqrt().max(1e-3);
                    let d = (p / norm).clamp(-1.0, 1.0);
                    self.band.push(i as u32);
                    self.delta.push(d);
                }
            }
        }
        signed_distance(&self.inside, width, height, &mut self.phi, &mut self.edt);
        for (&i, &d) in self.band.iter().zip(&self.delta) {
            let i = i as usize;
            // Keep the sign consistent with the mask: a value exactly 0 stays outside.
            self.phi[i] = if self.inside[i] {
                d.min(-1e-4)
            } else {
                d.max(0.0)
            };
        }
        self.rebuild_band(band);
        (changed, contour)
    }

    fn rebuild_band(&mut self, band: f32) {
        self.band.clear();
        for (i, &p) in self.phi.iter().enumerate() {
            if p.abs() <= band {
                self.band.push(i as u32);
            }
        }
    }
}
