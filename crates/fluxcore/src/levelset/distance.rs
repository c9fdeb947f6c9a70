//! The exact Euclidean distance transform behind the signed distance of a mask, and the
//! banded one the reinitialisations use.

use super::kernels::{near_columns, near_rows};

/// Squared-distance value standing for "no pixel of the set" (finite, so no inf - inf).
pub(super) const FAR: f32 = 1.0e20;

/// Scratch of the exact Euclidean distance transform.
#[derive(Debug, Default, Clone)]
pub struct EdtScratch {
    d_in: Vec<f32>,
    d_out: Vec<f32>,
    f: Vec<f32>,
    d: Vec<f32>,
    v: Vec<usize>,
    z: Vec<f32>,
    /// Row-major copies for views that are not row-major.
    pub(super) mask_tmp: Vec<bool>,
    pub(super) phi_tmp: Vec<f32>,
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
pub(super) fn signed_distance_slice(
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
pub(super) struct NearScratch {
    pub(super) col_in: Vec<u16>,
    pub(super) col_out: Vec<u16>,
    pub(super) best_in: Vec<u16>,
    pub(super) best_out: Vec<u16>,
    pub(super) run_in: Vec<u16>,
    pub(super) run_out: Vec<u16>,
    pub(super) outside: Vec<u16>,
}

/// Where [`signed_distance_near`] writes: pixel `(y, x)` goes to `start + y * stride + x`.
#[derive(Debug, Clone, Copy)]
pub(super) struct OutLayout {
    pub(super) start: usize,
    pub(super) stride: usize,
}

/// The signed distance of [`signed_distance`](super::signed_distance), exact where `|phi| <= reach - 0.5` and
/// `+-(reach + 0.5)` beyond (the sign is always right). A pixel within Euclidean distance
/// `reach` of another lies within `reach` columns of it, so per-column distances followed by
/// a `2 reach + 1` minimum along the rows are exact there: linear in the pixels, no
/// divisions, integer arithmetic. Used for the reinitialisations, where only the narrow
/// band matters. `reach` must be at most 180 (the squares stay below 2^16).
pub(super) fn signed_distance_near(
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
