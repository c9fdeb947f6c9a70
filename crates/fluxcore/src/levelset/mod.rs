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
/// analytic radius up to about `0.35 / g` (the unit test below), hence 1/3.
const CURVATURE_STABILITY: f32 = 1.0 / 3.0;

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

/// Scratch of [`signed_distance_near`]: squared, capped column distances and their row
/// minima on a grid padded by `reach` columns on both sides of every row. They are small
/// integers (at most `(reach + 1)^2 + reach^2`, below 2^16 for any valid band), so u16
/// holds them exactly and a vector holds twice as many as in f32.
#[derive(Debug, Default, Clone)]
struct NearScratch {
    col_in: Vec<u16>,
    col_out: Vec<u16>,
    best_in: Vec<u16>,
    best_out: Vec<u16>,
    run_in: Vec<u16>,
    run_out: Vec<u16>,
    outside: Vec<u16>,
}

/// Where [`signed_distance_near`] writes: pixel `(y, x)` goes to `start + y * stride + x`.
#[derive(Debug, Clone, Copy)]
struct OutLayout {
    start: usize,
    stride: usize,
}

/// The signed distance of [`signed_distance`], exact where `|phi| <= reach - 0.5` and
/// `+-(reach + 0.5)` beyond (the sign is always right). A pixel within Euclidean distance
/// `reach` of another lies within `reach` columns of it, so per-column distances followed by
/// a `2 reach + 1` minimum along the rows are exact there: linear in the pixels, no
/// divisions, integer arithmetic. Used for the reinitialisations, where only the narrow
/// band matters. `reach` must be at most 180 (the squares stay below 2^16).
fn signed_distance_near(
    mask: &[bool],
    width: usize,
    height: usize,
    reach: usize,
    phi: &mut [f32],
    layout: OutLayout,
    s: &mut NearScratch,
) {
    if width == 0 || height == 0 {
        return;
    }
    debug_assert!(reach <= 180);
    let cap = (reach + 1) as u16;
    let stride = width + 2 * reach;
    let len = stride * height;
    // The ghost columns hold the squared cap: never below a real candidate, so never
    // chosen.
    for v in [&mut s.col_in, &mut s.col_out] {
        v.clear();
        v.resize(len, cap * cap);
    }
    near_columns(mask, width, height, reach, cap, s);
    near_rows(mask, width, height, reach, cap, s, phi, layout);
}

/// The column passes of [`signed_distance_near`]: the squared vertical distance to the
/// nearest inside (`col_in`) and outside (`col_out`) pixel of the same column, capped; one
/// pass down the rows and one up, each over whole rows at once and branch-free, so they
/// vectorise.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
fn near_columns(
    mask: &[bool],
    width: usize,
    height: usize,
    reach: usize,
    cap: u16,
    s: &mut NearScratch,
) {
    let stride = width + 2 * reach;
    // All ones outside, 0 inside: the selects below are bitwise ands.
    s.outside.clear();
    s.outside
        .extend(mask.iter().map(|&m| u16::from(m).wrapping_sub(1)));
    for down in [true, false] {
        s.run_in.clear();
        s.run_in.resize(width, cap);
        s.run_out.clear();
        s.run_out.resize(width, cap);
        for k in 0..height {
            let y = if down { k } else { height - 1 - k };
            let out = &s.outside[y * width..(y + 1) * width];
            let row = y * stride + reach..y * stride + reach + width;
            let (cin, cout) = (&mut s.col_in[row.clone()], &mut s.col_out[row]);
            let (rin, rout) = (&mut s.run_in[..width], &mut s.run_out[..width]);
            for x in 0..width {
                let o = out[x];
                rin[x] = (rin[x] + 1).min(cap) & o;
                rout[x] = (rout[x] + 1).min(cap) & !o;
                if down {
                    cin[x] = rin[x];
                    cout[x] = rout[x];
                } else {
                    // The last pass also squares them, for the row pass.
                    let (vin, vout) = (cin[x].min(rin[x]), cout[x].min(rout[x]));
                    cin[x] = vin * vin;
                    cout[x] = vout * vout;
                }
            }
        }
    }
}

/// The row pass of [`signed_distance_near`]: per column offset `d`, one branch-free pass
/// over the whole padded grid (`min(dx^2 + dy^2)` to the nearest inside and outside pixel;
/// the ghost columns keep the rows apart), so the loops are long and vectorise.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
#[allow(clippy::too_many_arguments)]
fn near_rows(
    mask: &[bool],
    width: usize,
    height: usize,
    reach: usize,
    cap: u16,
    s: &mut NearScratch,
    phi: &mut [f32],
    layout: OutLayout,
) {
    let stride = width + 2 * reach;
    let len = stride * height;
    let cap2 = cap * cap;
    s.best_in.clear();
    s.best_in.extend_from_slice(&s.col_in);
    s.best_out.clear();
    s.best_out.extend_from_slice(&s.col_out);
    for d in 1..=reach.min(len / 2) {
        let dd = (d * d) as u16;
        let n = len - 2 * d;
        for (col, best) in [(&s.col_in, &mut s.best_in), (&s.col_out, &mut s.best_out)] {
            let (lo, hi, b) = (&col[..n], &col[2 * d..2 * d + n], &mut best[d..d + n]);
            for ((b, &l), &h) in b.iter_mut().zip(lo).zip(hi) {
                *b = (*b).min(dd + l.min(h));
            }
        }
    }
    for y in 0..height {
        let src = y * stride + reach..y * stride + reach + width;
        let (bin, bout) = (&s.best_in[src.clone()], &s.best_out[src]);
        let m = &mask[y * width..(y + 1) * width];
        let o = layout.start + y * layout.stride;
        let out = &mut phi[o..o + width];
        for x in 0..width {
            let din = f32::from(bin[x].min(cap2)).sqrt();
            let dout = f32::from(bout[x].min(cap2)).sqrt();
            out[x] = if m[x] { 0.5 - dout } else { din - 0.5 };
        }
    }
}

/// A `width x height` grid stored with a one-pixel ghost border (`(width + 2) x (height +
/// 2)`), so the difference stencils need no bounds logic; [`replicate_border`] fills the
/// ghosts with the nearest edge values (the "replicated edges" of the scheme).
#[derive(Debug, Default, Clone)]
struct Padded {
    data: Vec<f32>,
    width: usize,
    height: usize,
}

impl Padded {
    fn stride(&self) -> usize {
        self.width + 2
    }

    /// Resizes for a `width x height` grid (contents unspecified).
    fn reshape(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        // Slack past the last row: the band's rows are computed in whole vector chunks
        // (`CHUNK`), which may read up to a chunk beyond the last pixel.
        self.data
            .resize((width + 2) * (height + 2) + CHUNK + 2, 0.0);
    }

    /// Index of grid pixel `(y, x)`.
    #[inline(always)]
    fn at(&self, y: usize, x: usize) -> usize {
        (y + 1) * self.stride() + x + 1
    }

    /// Copies a row-major `width x height` grid in and fills the ghosts.
    fn load(&mut self, src: &[f32], width: usize, height: usize) {
        self.reshape(width, height);
        let st = self.stride();
        for y in 0..height {
            self.data[(y + 1) * st + 1..(y + 1) * st + 1 + width]
                .copy_from_slice(&src[y * width..(y + 1) * width]);
        }
        replicate_border(self);
    }
}

/// Fills the ghost border with the nearest edge values (corners with the corner pixel).
fn replicate_border(p: &mut Padded) {
    let (w, h, st) = (p.width, p.height, p.stride());
    if w == 0 || h == 0 {
        return;
    }
    for y in 1..=h {
        p.data[y * st] = p.data[y * st + 1];
        p.data[y * st + w + 1] = p.data[y * st + w];
    }
    p.data.copy_within(st..2 * st, 0);
    p.data.copy_within(h * st..(h + 1) * st, (h + 1) * st);
}

/// Rates `d(phi)/dt` of eq. 15 for the `out.len()` consecutive pixels of one row starting
/// at padded index `start` (see the module docs for the scheme), writing `dt * rate` into
/// `out`. `INWARD` (`c >= 0`) selects the upwind side of the propagation term.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rates_row<const INWARD: bool>(
    phi: &[f32],
    g: &[f32],
    gx: &[f32],
    gy: &[f32],
    stride: usize,
    start: usize,
    c: f32,
    dt: f32,
    out: &mut [f32],
) {
    let n = out.len();
    // Rows above, at and below, each with one pixel of context on both sides.
    let up = &phi[start - stride - 1..start - stride + n + 1];
    let mid = &phi[start - 1..start + n + 1];
    let down = &phi[start + stride - 1..start + stride + n + 1];
    let g = &g[start..start + n];
    let gx = &gx[start..start + n];
    let gy = &gy[start..start + n];
    // Equal lengths stated up front so the loop below compiles without bounds checks and
    // vectorises.
    let (up, mid, down) = (&up[..n + 2], &mid[..n + 2], &down[..n + 2]);
    let (g, gx, gy, out) = (&g[..n], &gx[..n], &gy[..n], &mut out[..n]);
    for j in 0..n {
        let p = mid[j + 1];
        let (pl, pr, pu, pd) = (mid[j], mid[j + 2], up[j + 1], down[j + 1]);
        let dmx = p - pl;
        let dpx = pr - p;
        let dmy = p - pu;
        let dpy = pd - p;
        let gi = g[j];
        // Propagation: phi_t + F |grad phi| = 0 with F = -g c.
        let f = -gi * c;
        let prop = if INWARD {
            let (a, b) = (dmx.min(0.0), dpx.max(0.0));
            let (e, h) = (dmy.min(0.0), dpy.max(0.0));
            -f * (a * a + b * b + e * e + h * h).sqrt()
        } else {
            let (a, b) = (dmx.max(0.0), dpx.min(0.0));
            let (e, h) = (dmy.max(0.0), dpy.min(0.0));
            -f * (a * a + b * b + e * e + h * h).sqrt()
        };
        // Curvature (eq. 16), central differences.
        let phx = 0.5 * (pr - pl);
        let phy = 0.5 * (pd - pu);
        let phxx = pr - 2.0 * p + pl;
        let phyy = pd - 2.0 * p + pu;
        let phxy = 0.25 * (down[j + 2] - down[j] - up[j + 2] + up[j]);
        let grad2 = phx * phx + phy * phy;
        let num = phxx * phy * phy - 2.0 * phx * phy * phxy + phyy * phx * phx;
        let e2 = grad2 + 1e-6;
        // max/min rather than clamp: clamp's NaN semantics keep the loop scalar.
        #[allow(clippy::manual_clamp)]
        let k = (num / (e2 * e2.sqrt())).max(-1.0).min(1.0);
        let curv = gi * k * grad2.sqrt();
        // Advection grad g . grad phi, upwinded along V = -grad g.
        let (gxi, gyi) = (gx[j], gy[j]);
        let adv = gxi * if gxi < 0.0 { dmx } else { dpx } + gyi * if gyi < 0.0 { dmy } else { dpy };
        out[j] = dt * (prop + curv + adv);
    }
}

/// `g` and its central-difference gradient, padded.
#[derive(Debug, Default, Clone)]
struct Speed {
    g: Padded,
    gx: Padded,
    gy: Padded,
}

impl Speed {
    fn load(&mut self, g: &[f32], width: usize, height: usize) {
        self.g.load(g, width, height);
        self.gx.reshape(width, height);
        self.gy.reshape(width, height);
        let st = self.g.stride();
        // The ghosts of g replicate its edges, which is what central_gradient does.
        for y in 0..height {
            for x in 0..width {
                let i = (y + 1) * st + x + 1;
                self.gx.data[i] = 0.5 * (self.g.data[i + 1] - self.g.data[i - 1]);
                self.gy.data[i] = 0.5 * (self.g.data[i + st] - self.g.data[i - st]);
            }
        }
    }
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
    let mut sp = Speed::default();
    sp.load(g, width, height);
    let mut p = Padded::default();
    p.load(phi, width, height);
    let mut out = phi.to_vec();
    let mut row = vec![0.0f32; width];
    for y in 0..height {
        let start = p.at(y, 0);
        let args = (
            &p.data,
            &sp.g.data,
            &sp.gx.data,
            &sp.gy.data,
            p.stride(),
            start,
        );
        if c >= 0.0 {
            rates_row::<true>(
                args.0, args.1, args.2, args.3, args.4, args.5, c, dt, &mut row,
            );
        } else {
            rates_row::<false>(
                args.0, args.1, args.2, args.3, args.4, args.5, c, dt, &mut row,
            );
        }
        for (o, d) in out[y * width..(y + 1) * width].iter_mut().zip(&row) {
            *o += d;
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

/// Rates are computed in runs of whole multiples of this many pixels (the extra ones are
/// discarded): rows of the band are short, and a loop whose trip count is below the
/// vector width times the unroll factor would run in its scalar remainder.
const CHUNK: usize = 32;

/// One explicit step of eq. 15 on the band (rates first, then the update, so the step is
/// the same Jacobi update as [`levelset_step`]); returns the largest |change|. The rates
/// are computed over `runs` (which cover the spans, see [`ContourSolver::rebuild_band`])
/// into `delta`, indexed like `phi`; only the spans' pixels are updated. Compiled for
/// AVX2 too and chosen at run time: this loop is most of the solver's work.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
#[allow(clippy::too_many_arguments)]
fn step_band(
    phi: &mut [f32],
    speed: &Speed,
    stride: usize,
    runs: &[Span],
    weight: &[f32],
    delta: &mut [f32],
    c: f32,
    dt: f32,
) -> f32 {
    for run in runs {
        let (start, len) = (
            run.start as usize,
            run.len.div_ceil(CHUNK as u32) as usize * CHUNK,
        );
        // The solver's c is validated > 0: the front moves inwards.
        rates_row::<true>(
            phi,
            &speed.g.data,
            &speed.gx.data,
            &speed.gy.data,
            stride,
            start,
            c,
            dt,
            &mut delta[start..start + len],
        );
    }
    // The update, over the runs with the band's 0/1 weights (whole vectors, no short
    // loops); the largest |change| is kept per lane, so that reduction vectorises too.
    const LANES: usize = 16;
    let mut lane_max = [0.0f32; LANES];
    for run in runs {
        let (start, len) = (run.start as usize, run.len as usize);
        let p = &mut phi[start..start + len];
        let d = &delta[start..start + len];
        let w = &weight[start..start + len];
        let mut pc = p.chunks_exact_mut(LANES);
        let mut dc = d.chunks_exact(LANES);
        let mut wc = w.chunks_exact(LANES);
        for ((p, d), w) in (&mut pc).zip(&mut dc).zip(&mut wc) {
            for k in 0..LANES {
                let step = d[k] * w[k];
                p[k] += step;
                lane_max[k] = lane_max[k].max(step.abs());
            }
        }
        for ((p, d), w) in pc
            .into_remainder()
            .iter_mut()
            .zip(dc.remainder())
            .zip(wc.remainder())
        {
            let step = d * w;
            *p += step;
            lane_max[0] = lane_max[0].max(step.abs());
        }
    }
    lane_max.iter().fold(0.0f32, |a, &b| a.max(b))
}

/// A run of consecutive pixels of the padded grid: start index and length.
#[derive(Debug, Clone, Copy)]
struct Span {
    start: u32,
    len: u32,
}

/// Spans closer than this many pixels (of the padded grid, ghosts included) share one run
/// of the rate computation: computing the rates of the pixels between is cheaper than
/// starting another vector loop and rounding it up to whole chunks.
const RUN_GAP: u32 = 2 * CHUNK as u32;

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
mod tests {
    use super::*;

    fn disk_mask(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Vec<bool> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                (x - cx).hypot(y - cy) <= r
            })
            .collect()
    }

    fn brute_signed_distance(mask: &[bool], w: usize, h: usize) -> Vec<f32> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let mut best = f32::INFINITY;
                for j in 0..w * h {
                    if mask[j] != mask[i] {
                        let (xx, yy) = ((j % w) as f32, (j / w) as f32);
                        best = best.min((x - xx).hypot(y - yy));
                    }
                }
                if best.is_infinite() {
                    best = (w + h) as f32;
                }
                if mask[i] {
                    -(best - 0.5)
                } else {
                    best - 0.5
                }
            })
            .collect()
    }

    #[test]
    fn signed_distance_equals_brute_force() {
        let (w, h) = (23, 17);
        let mut state = 12345u32;
        let mask: Vec<bool> = (0..w * h)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                state >> 28 == 0
            })
            .collect();
        let mut phi = vec![0.0; w * h];
        signed_distance(&mask, w, h, &mut phi, &mut EdtScratch::default());
        let want = brute_signed_distance(&mask, w, h);
        for (a, b) in phi.iter().zip(&want) {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
    }

    #[test]
    fn signed_distance_of_empty_and_full_masks() {
        let mut phi = vec![0.0; 12];
        signed_distance(&[false; 12], 4, 3, &mut phi, &mut EdtScratch::default());
        assert!(phi.iter().all(|&p| p == 6.5));
        signed_distance(&[true; 12], 4, 3, &mut phi, &mut EdtScratch::default());
        assert!(phi.iter().all(|&p| p == -6.5));
    }

    #[test]
    fn disk_signed_distance_is_exact_to_a_pixel() {
        let (w, h, r) = (81, 81, 25.0);
        let mask = disk_mask(w, h, 40.0, 40.0, r);
        let mut phi = vec![0.0; w * h];
        signed_distance(&mask, w, h, &mut phi, &mut EdtScratch::default());
        for (i, &p) in phi.iter().enumerate() {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let exact = (x - 40.0).hypot(y - 40.0) - r;
            assert!((p - exact).abs() <= 1.0, "at ({x}, {y}): {p} vs {exact}");
        }
    }

    #[test]
    fn banded_distance_is_exact_within_reach() {
        let (w, h) = (40, 30);
        let mask: Vec<bool> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                ((x * 7 + y * 3) % 11 < 4) && x > 5 && y > 3 || (x / 9 + y / 7) % 3 == 0
            })
            .collect();
        let mut exact = vec![0.0; w * h];
        signed_distance(&mask, w, h, &mut exact, &mut EdtScratch::default());
        let mut near = vec![0.0; w * h];
        let reach = 4;
        signed_distance_near(
            &mask,
            w,
            h,
            reach,
            &mut near,
            OutLayout {
                start: 0,
                stride: w,
            },
            &mut NearScratch::default(),
        );
        for (a, b) in near.iter().zip(&exact) {
            assert_eq!(a.signum(), b.signum());
            if b.abs() <= reach as f32 - 0.5 {
                assert!((a - b).abs() < 1e-5, "{a} vs {b}");
            } else {
                assert!(a.abs() >= reach as f32 - 0.5 - 1e-5);
            }
        }
    }

    #[test]
    fn banded_distance_is_exact_at_the_widest_band() {
        // band = 50 (the largest valid) needs reach 52: the u16 squares must not overflow.
        let (w, h) = (150, 140);
        let mask: Vec<bool> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                (x - 40.0).hypot(y - 70.0) < 12.0 || (x > 110.0 && y > 20.0 && y < 30.0)
            })
            .collect();
        let mut exact = vec![0.0; w * h];
        signed_distance(&mask, w, h, &mut exact, &mut EdtScratch::default());
        let reach = 52;
        let mut near = vec![0.0; w * h];
        let layout = OutLayout {
            start: 0,
            stride: w,
        };
        signed_distance_near(
            &mask,
            w,
            h,
            reach,
            &mut near,
            layout,
            &mut NearScratch::default(),
        );
        for (a, b) in near.iter().zip(&exact) {
            if b.abs() <= reach as f32 - 0.5 {
                assert!((a - b).abs() < 1e-4, "{a} vs {b}");
            } else {
                assert!(a.abs() >= reach as f32 - 0.5 - 1e-4 && a.signum() == b.signum());
            }
        }
    }

    fn area_radius(mask: &[bool]) -> f32 {
        (mask.iter().filter(|&&m| m).count() as f32 / std::f32::consts::PI).sqrt()
    }

    #[test]
    fn circle_shrinks_at_speed_c_plus_curvature() {
        // g = 1: dr/dt = -(c + 1/r) (eq. 15 with the curvature of a circle), at the largest
        // time step the solver takes (0.5: the propagation and curvature bounds meet).
        let (w, h, r0) = (101, 101, 40.0f32);
        let mask = disk_mask(w, h, 50.0, 50.0, r0);
        let g = vec![1.0f32; w * h];
        let cfg = ContourConfig {
            max_iterations: 40,
            convergence: 0.0,
            ..ContourConfig::default()
        };
        let mut solver = ContourSolver::default();
        let mut out = vec![false; w * h];
        let stats = solver.evolve(&g, w, h, &mask, &cfg, &mut out);
        assert_eq!(stats.iterations, 40);
        let t = stats.dt * stats.iterations as f32;
        // Integrate dr/dt = -(c + 1/r) numerically.
        let (mut r, steps) = (area_radius(&mask), 10_000);
        for _ in 0..steps {
            r -= (cfg.c + 1.0 / r) * t / steps as f32;
        }
        let got = area_radius(&out);
        assert!((got - r).abs() < 1.0, "radius {got}, expected {r}");
        assert!(got < area_radius(&mask) - 5.0);
    }

    #[test]
    fn contour_started_outside_a_strong_edge_stops_on_it() {
        // A bright disk of radius 12: g = exp(-|grad|) is ~0 on its rim.
        let (w, h) = (61, 61);
        let object = disk_mask(w, h, 30.0, 30.0, 12.0);
        let img: Vec<f32> = object
            .iter()
            .map(|&o| if o { 200.0 } else { 50.0 })
            .collect();
        let ir = ndarray::Array2::from_shape_vec((h, w), img).unwrap();
        let edges = crate::edges::EdgeIndicators::new(crate::edges::EdgeConfig::default()).unwrap();
        let maps = edges
            .compute(crate::frame::FrameView::F32(ir.view()), None)
            .unwrap();
        let g: Vec<f32> = maps.g_f.iter().copied().collect();
        let init = disk_mask(w, h, 30.0, 30.0, 22.0);
        let mut solver = ContourSolver::default();
        let mut out = vec![false; w * h];
        let stats = solver.evolve(&g, w, h, &init, &ContourConfig::default(), &mut out);
        assert!(stats.converged, "{stats:?}");
        let r = area_radius(&out);
        assert!((r - 12.5).abs() < 1.5, "stopped at radius {r}");
        // It also stays there: twice the iterations change nothing material.
        let cfg = ContourConfig {
            max_iterations: 2 * stats.iterations,
            convergence: 0.0,
            ..ContourConfig::default()
        };
        let mut out2 = vec![false; w * h];
        solver.evolve(&g, w, h, &init, &cfg, &mut out2);
        assert!((area_radius(&out2) - r).abs() < 1.0);
    }

    #[test]
    fn step_on_a_plane_moves_it_by_c_dt() {
        let (w, h) = (20, 10);
        let phi: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 - 9.5).collect();
        let g = vec![1.0; w * h];
        let out = levelset_step(&phi, &g, w, h, 1.0, 0.25).unwrap();
        for y in 0..h {
            for x in 1..w - 1 {
                let i = y * w + x;
                assert!((out[i] - phi[i] - 0.25).abs() < 1e-6);
            }
        }
        assert!(levelset_step(&phi, &g[1..], w, h, 1.0, 0.25).is_err());
    }
}
