//! The tuned loops of the level-set solver: the rate of eq. 15 along a row, the band update,
//! and the column and row passes of the banded distance. They are written to vectorise
//! (branch-free, equal-length slices, whole chunks) and compiled for AVX2 and AVX-512 too,
//! chosen at run time; docs/segment-kernels.md says why they are shaped as they are.

use super::distance::{NearScratch, OutLayout};
use super::grid::{Span, Speed, CHUNK};

/// The column passes of [`signed_distance_near`](super::distance::signed_distance_near): the squared vertical distance to the
/// nearest inside (`col_in`) and outside (`col_out`) pixel of the same column, capped; one
/// pass down the rows and one up, each over whole rows at once and branch-free, so they
/// vectorise.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
pub(super) fn near_columns(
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

/// The row pass of [`signed_distance_near`](super::distance::signed_distance_near): per column offset `d`, one branch-free pass
/// over the whole padded grid (`min(dx^2 + dy^2)` to the nearest inside and outside pixel;
/// the ghost columns keep the rows apart), so the loops are long and vectorise.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
#[allow(clippy::too_many_arguments)]
pub(super) fn near_rows(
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

/// Rates `d(phi)/dt` of eq. 15 for the `out.len()` consecutive pixels of one row starting
/// at padded index `start` (see the module docs for the scheme), writing `dt * rate` into
/// `out`. `INWARD` (`c >= 0`) selects the upwind side of the propagation term.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn rates_row<const INWARD: bool>(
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

/// One explicit step of eq. 15 on the band (rates first, then the update, so the step is
/// the same Jacobi update as [`levelset_step`](super::levelset_step)); returns the largest |change|. The rates
/// are computed over `runs` (which cover the spans, see `ContourSolver::rebuild_band`)
/// into `delta`, indexed like `phi`; only the spans' pixels are updated. Compiled for
/// AVX2 too and chosen at run time: this loop is most of the solver's work.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
#[allow(clippy::too_many_arguments)]
pub(super) fn step_band(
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
