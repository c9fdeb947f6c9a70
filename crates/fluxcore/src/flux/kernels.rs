//! The tuned loops of the detector: the temporal pass, the interleaved horizontal passes,
//! the fused vertical pass and energy, the box average fused with the running temporal mean,
//! the threshold, each compiled for AVX-512 and AVX2 (`multiversion`) and chosen at run time.
//!
//! **These loops must stay bit-identical** (the golden tests in `tests/golden.rs` check the
//! traces and masks bit for bit): the order of every sum and multiply-add is part of the
//! result. The algorithm they compute is described in `mod.rs`, which is the place to edit
//! it; why the loops look as they do is in `docs/flux-kernels.md`.

use super::layout::{
    tile_row_offset, BandScratch, MeanBound, RawFrames, RawLayout, TileColumns, LANES, MAX_NDT,
};
use crate::aligned::AlignedBuf;
use crate::dispatch;
use crate::filters::madd;
use crate::morphology::packed_words;

/// Read-only inputs shared by all bands of one frame.
pub(super) struct BandContext<'a> {
    pub(super) h: usize,
    pub(super) w: usize,
    pub(super) tiles: &'a [(usize, usize)],
    pub(super) raw: RawFrames<'a>,
    /// Where each band's tiles find the raw frames ([`RawLayout`]).
    pub(super) raw_layout: &'a RawLayout,
    pub(super) band_rows: usize,
    pub(super) n_dt: usize,
    pub(super) dt1: &'a [f32],
    pub(super) dt2: &'a [f32],
    pub(super) dx: &'a [f32],
    pub(super) px: &'a [f32],
    /// Side W of the W x W spatial average (n_as, odd).
    pub(super) n_as: usize,
    /// 1 / W^2.
    pub(super) inv_box_area: f32,
    pub(super) inv_n_at: f32,
    pub(super) threshold: f32,
    /// n_at, the energy FIFO's length.
    pub(super) n_at: usize,
    /// The FIFO slot this frame's energy goes into (its oldest energy).
    pub(super) slot: usize,
    /// The other energy FIFO slots, those before `slot` and those after it, in slot order,
    /// for the tile rows whose mean is summed exactly ([`mean_is_exact_enough`]).
    pub(super) others: (&'a [AlignedBuf<f32>], &'a [AlignedBuf<f32>]),
    /// True on a stream's first frame: the FIFO and the running mean are all zeros, exact.
    pub(super) first: bool,
}

/// The magnitude of `v` as bits that order like `|v|` when compared as integers, NaN above
/// infinity: the running maxima of the error bounds are integer maxima, which vectorise
/// and cannot lose a NaN.
#[inline(always)]
pub(super) fn magnitude(v: f32) -> u32 {
    v.to_bits() & 0x7fff_ffff
}

/// The value of a [`magnitude`] (NaN for NaN).
#[inline(always)]
fn magnitude_value(m: u32) -> f64 {
    f64::from(f32::from_bits(m))
}

/// Running updates of the temporal mean between exact sums, at most: the bound of
/// [`mean_is_exact_enough`] then stays below that of a stream whose values never exceed
/// those of the current window and whose mean was summed exactly every this many frames
/// (the periodic recompute the detector had before).
const MEAN_UPDATES: u32 = 64;

/// Running updates of the vertical box sum between exact sums, at most (see
/// [`col_sum_is_exact_enough`]). A fresh sum costs W row additions instead of two, so this
/// can be small.
const COL_SUM_UPDATES: u32 = 32;

/// Whether the running sum, with error at most `(fresh + per_update * updates) u M` (`u`
/// the unit roundoff, `M` the largest magnitude that entered it: `since`), stays within
/// `(fresh + per_update * limit) u W` (`W` the largest magnitude in its window after this
/// update: at least `window`) after one more update. If so the update may run; if not the
/// sum is recomputed exactly. Both sides hold the same `u`, so it is left out.
///
/// After the update the bound is `(fresh + per_update * (updates + 1)) u max(since, new)`,
/// with `new` the largest magnitude the update adds, and the window's largest magnitude is
/// at least `max(window, new)`. With `since` no larger than `window` times the factor below
/// and `updates + 1 <= limit`, both the case `new <= since` and the case `new > since` are
/// within the tolerance. A non-finite `since` always asks for an exact sum (an infinity or
/// NaN that has left the window would otherwise stay in the sum).
#[inline(always)]
fn running_stays_within(
    (fresh, per_update, limit): (f64, f64, u32),
    updates: u32,
    since: u32,
    window: u32,
) -> bool {
    let since = magnitude_value(since);
    updates < limit
        && since.is_finite()
        && (fresh + per_update * f64::from(updates + 1)) * since
            <= (fresh + per_update * f64::from(limit)) * magnitude_value(window)
}

/// Whether a tile row's running temporal mean may take this frame's running update, or must
/// be summed exactly from the FIFO instead (`ctx.slot` is the slot being replaced).
///
/// # The bound
///
/// Let `u = f32::EPSILON / 2`, `n = n_at`, `S` the exact mean of the FIFO's values (as
/// stored) and `t` the running mean. `M` bounds the magnitude of every value in the FIFO at
/// the last exact sum and of every value added since (`since`); the values an update
/// removes are among those, and `|S| <= M`.
///
/// * Exact sum, `t = fl(fl(sum) * fl(1/n))`: the `n - 1` additions err by at most
///   `(n - 1) u n M`, the reciprocal and the product by `u` each of `|S|`: `|t - S| <=
///   (n + 1) u M` (plus terms in `u^2`, covered by counting `n + 2`).
/// * Running update, `t' = fl(t + fl(fl(new - old) * fl(1/n)))`: `|new - old| <= 2 M`; the
///   difference, reciprocal and product err by `u` each of the increment, at most
///   `3 u 2M / n <= 2 u M` for `n >= 3` (for `n = 1` the reciprocal and product are exact:
///   `2 u M`); the sum errs by `u |t'| <= u (M + err)`. So each update adds at most
///   `3 u M + u err`, which `4 u M` covers while `err` is small against `M / u` (always,
///   with at most [`MEAN_UPDATES`] updates).
///
/// Hence `|t - S| <= (n + 2 + 4 k) u M` after `k` running updates. Each frame the decision
/// ([`running_stays_within`]) keeps that below `(n + 2 + 4 MEAN_UPDATES) u M_w`, `M_w`
/// the largest magnitude in the tile row's current window, whatever came before it: once a
/// spike, step or saturated pixel has left the window the mean is summed exactly (on that
/// frame, as the decision comes before the update). The slot maxima are those of the tile
/// row, so a large value anywhere in it makes the tolerance of the whole row larger; each
/// pixel's actual error scales with its own values.
#[inline(always)]
fn mean_is_exact_enough(ctx: &BandContext<'_>, b: &MeanBound, tile_row: usize) -> bool {
    let n = ctx.n_at;
    let maxima = &b.slot_max[tile_row * n..(tile_row + 1) * n];
    let window = maxima
        .iter()
        .enumerate()
        .filter(|&(s, _)| s != ctx.slot)
        .fold(0, |m, (_, &v)| m.max(v));
    let fresh = n as f64 + 2.0;
    running_stays_within(
        (fresh, 4.0, MEAN_UPDATES),
        b.updates[tile_row],
        b.since[tile_row],
        window,
    )
}

/// Records a tile row's new FIFO row (largest magnitude `new`) in its bound, after a
/// running update or (`exact`) an exact sum.
#[inline(always)]
fn record_mean(ctx: &BandContext<'_>, b: &mut MeanBound, tile_row: usize, new: u32, exact: bool) {
    let n = ctx.n_at;
    let maxima = &mut b.slot_max[tile_row * n..(tile_row + 1) * n];
    maxima[ctx.slot] = new;
    if exact {
        b.since[tile_row] = maxima.iter().fold(0, |m, &v| m.max(v));
        b.updates[tile_row] = 0;
    } else {
        b.since[tile_row] = b.since[tile_row].max(new);
        b.updates[tile_row] += 1;
    }
}

/// Whether the running vertical box sum of a tile may take the next row's update `c += a -
/// b`, or must be summed afresh from the `2r + 1 = W` energy rows of its window, by the
/// bound of [`running_stays_within`].
///
/// # The bound
///
/// With `u` the unit roundoff and `M` the largest magnitude of an energy row summed since
/// the last fresh sum (`since`, the rows added and the ones in the fresh sum):
/// a fresh sum of `W` rows errs by at most `(W - 1) u W M`; an update by `u M` in the
/// difference (energies are sums of squares, `|a - b| <= M`) and by `u |c'| <= u (W M +
/// err)` in the sum: `(W + 1) u M` plus `u err`, which `(W + 2) u M` covers. So after `k`
/// updates `|c - C| <= (W (W - 1) + 1 + (W + 2) k) u M`, kept below `(W (W - 1) + 1 + (W +
/// 2) COL_SUM_UPDATES) u M_w` for `M_w` the largest energy in the current window: the
/// energy of a row does not depend on the rows above its box within the band.
#[inline(always)]
fn col_sum_is_exact_enough(n_as: usize, updates: u32, since: u32, window: u32) -> bool {
    let w = n_as as f64;
    let fresh = w * (w - 1.0) + 1.0;
    running_stays_within((fresh, w + 2.0, COL_SUM_UPDATES), updates, since, window)
}

/// `d1 = sum_k dt1[k] f_k`, `d2 = sum_k dt2[k] f_k` over one row of the n_dt raw frames,
/// which starts at `offs.0` in each frame but the newest, and at `offs.1` in that.
#[inline(always)]
fn temporal_row<const FMA: bool, T: Copy + Into<f32>>(
    frames: &[&[T]],
    off: (usize, usize),
    dt1: &[f32],
    dt2: &[f32],
    d1: &mut [f32],
    d2: &mut [f32],
) {
    match frames.len() {
        3 => temporal_row_fixed::<FMA, T, 3>(frames, off, dt1, dt2, d1, d2),
        5 => temporal_row_fixed::<FMA, T, 5>(frames, off, dt1, dt2, d1, d2),
        _ => temporal_row_fixed::<FMA, T, 7>(frames, off, dt1, dt2, d1, d2),
    }
}

#[inline(always)]
fn temporal_row_fixed<const FMA: bool, T: Copy + Into<f32>, const K: usize>(
    frames: &[&[T]],
    (off, off_newest): (usize, usize),
    dt1: &[f32],
    dt2: &[f32],
    d1: &mut [f32],
    d2: &mut [f32],
) {
    let n = d1.len();
    let d2 = &mut d2[..n];
    let (mut a, mut b) = ([0.0f32; K], [0.0f32; K]);
    a.copy_from_slice(&dt1[..K]);
    b.copy_from_slice(&dt2[..K]);
    let rows: [&[T]; K] = std::array::from_fn(|k| {
        let o = if k + 1 == K { off_newest } else { off };
        &frames[k][o..o + n]
    });
    if n < LANES {
        for x in 0..n {
            let (mut s1, mut s2) = (0.0f32, 0.0f32);
            for k in 0..K {
                let v: f32 = rows[k][x].into();
                s1 = madd::<FMA>(a[k], v, s1);
                s2 = madd::<FMA>(b[k], v, s2);
            }
            d1[x] = s1;
            d2[x] = s2;
        }
        return;
    }
    // Whole blocks counted from n, so that LLVM drops the per-row bounds checks; then one
    // block ending at n, overlapping the last one.
    let full = n / LANES;
    for blk in 0..full {
        temporal_block::<FMA, T, K>(&rows, blk * LANES, &a, &b, d1, d2);
    }
    if !n.is_multiple_of(LANES) {
        temporal_block::<FMA, T, K>(&rows, n - LANES, &a, &b, d1, d2);
    }
}

/// One block of [`temporal_row_fixed`] at `x0`. A function, not a closure: closures do not
/// inherit the caller's target features.
#[inline(always)]
fn temporal_block<const FMA: bool, T: Copy + Into<f32>, const K: usize>(
    rows: &[&[T]; K],
    x0: usize,
    a: &[f32; K],
    b: &[f32; K],
    d1: &mut [f32],
    d2: &mut [f32],
) {
    let (mut s1, mut s2) = ([0.0f32; LANES], [0.0f32; LANES]);
    for k in 0..K {
        let src = &rows[k][x0..x0 + LANES];
        for l in 0..LANES {
            let v: f32 = src[l].into();
            s1[l] = madd::<FMA>(a[k], v, s1[l]);
            s2[l] = madd::<FMA>(b[k], v, s2[l]);
        }
    }
    d1[x0..x0 + LANES].copy_from_slice(&s1);
    d2[x0..x0 + LANES].copy_from_slice(&s2);
}

/// [`temporal_row`] of one tile row over the first n_dt `frames`, the newest frame's row then
/// copied into its block of the FIFO while it is in cache (with `copy`: the band's part of
/// the newest slot, as bytes, and where that part starts in the slot).
#[inline(always)]
fn temporal_and_copy<const FMA: bool, T: bytemuck::Pod + Into<f32>>(
    ctx: &BandContext<'_>,
    frames: &[&[T]],
    (off, off_newest): (usize, usize),
    d1: &mut [f32],
    d2: &mut [f32],
    copy: Option<&mut (&mut [u8], usize)>,
) {
    let n = d1.len();
    let frames = &frames[..ctx.n_dt];
    temporal_row::<FMA, T>(frames, (off, off_newest), ctx.dt1, ctx.dt2, d1, d2);
    if let (Some((dst, base)), Some(newest)) = (copy, frames.last()) {
        let src: &[u8] = bytemuck::cast_slice(&newest[off_newest..off_newest + n]);
        let to = (off - *base) * std::mem::size_of::<T>();
        dst[to..to + src.len()].copy_from_slice(src);
    }
}

/// Fills the margins of a row whose `w` values start at `buf[pad]`: the first value into
/// the `pad` before it, the last value into everything after it (the block padding of the
/// horizontal passes reads up to `pad` past the padded width).
#[inline(always)]
fn pad_row(buf: &mut [f32], pad: usize, w: usize) {
    let (first, last) = (buf[pad], buf[pad + w - 1]);
    buf[..pad].fill(first);
    buf[pad + w..].fill(last);
}

/// The three horizontal passes of one row, `d_x(D1)`, `p_x(D1)` and `p_x(D2)`, written
/// interleaved: block `b` of `out` holds the [`LANES`] pixels `b * LANES..` of each pass in
/// turn. The vertical pass then reads all three through one pointer per row (with three
/// separate rings it needs 3 n_ds pointers, more than x86-64 has registers for).
/// `d1` and `d2` have `K / 2` replicated margins and `2 LANES` values from the last block's
/// start on (`K <= LANES`; what lies past the margins is read but unused).
#[inline(always)]
fn horizontal_blocks<const FMA: bool, const K: usize>(
    d1: &[f32],
    d2: &[f32],
    dx: &[f32],
    px: &[f32],
    out: &mut [f32],
) {
    let (mut dw, mut pw) = ([0.0f32; K], [0.0f32; K]);
    dw.copy_from_slice(&dx[..K]);
    pw.copy_from_slice(&px[..K]);
    for (b, blk) in out.chunks_exact_mut(3 * LANES).enumerate() {
        let x0 = b * LANES;
        // One fixed window per block: per-tap slices would cost a bounds check each.
        let (Ok(a), Ok(c)) = (
            <&[f32; 2 * LANES]>::try_from(&d1[x0..x0 + 2 * LANES]),
            <&[f32; 2 * LANES]>::try_from(&d2[x0..x0 + 2 * LANES]),
        ) else {
            return;
        };
        let (mut gx, mut s1, mut s2) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        for k in 0..K {
            let (ak, ck) = (&a[k..k + LANES], &c[k..k + LANES]);
            for l in 0..LANES {
                gx[l] = madd::<FMA>(dw[k], ak[l], gx[l]);
                s1[l] = madd::<FMA>(pw[k], ak[l], s1[l]);
                s2[l] = madd::<FMA>(pw[k], ck[l], s2[l]);
            }
        }
        blk[..LANES].copy_from_slice(&gx);
        blk[LANES..2 * LANES].copy_from_slice(&s1);
        blk[2 * LANES..].copy_from_slice(&s2);
    }
}

/// One energy row `I_xt^2 + I_yt^2 + I_tt^2` from the interleaved horizontal-pass rows at
/// `rows` of `h3`, all three vertical passes in one sweep (one store per pixel); returns
/// the row's largest [`magnitude`].
#[inline(always)]
fn vertical_energy<const FMA: bool, const K: usize>(
    h3: &[f32],
    rows: &[usize; MAX_NDT],
    p: &[f32],
    d: &[f32],
    out: &mut [f32],
) -> u32 {
    let len = 3 * out.len();
    let (mut pw, mut dw) = ([0.0f32; K], [0.0f32; K]);
    pw.copy_from_slice(&p[..K]);
    dw.copy_from_slice(&d[..K]);
    let src: [&[f32]; K] = std::array::from_fn(|k| &h3[rows[k]..rows[k] + len]);
    let mut mx = [0u32; LANES];
    for (b, o) in out.chunks_exact_mut(LANES).enumerate() {
        let (mut ixt, mut iyt, mut itt) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        for k in 0..K {
            let blk = &src[k][3 * LANES * b..3 * LANES * (b + 1)];
            for l in 0..LANES {
                ixt[l] = madd::<FMA>(pw[k], blk[l], ixt[l]);
                iyt[l] = madd::<FMA>(dw[k], blk[LANES + l], iyt[l]);
                itt[l] = madd::<FMA>(pw[k], blk[2 * LANES + l], itt[l]);
            }
        }
        for l in 0..LANES {
            o[l] = ixt[l] * ixt[l] + iyt[l] * iyt[l] + itt[l] * itt[l];
            mx[l] = mx[l].max(magnitude(o[l]));
        }
    }
    mx.into_iter().fold(0, u32::max)
}

/// A band's part of the running trace (band-tile order), and of the result's trace
/// (row-major; `None` while the energy FIFO fills).
pub(super) type TraceRows<'a> = (&'a mut [f32], Option<&'a mut [f32]>);

/// Computes one band of rows `y0..y0 + slot.len()/w`: the spatially averaged energy (written
/// into the FIFO `slot`), the running temporal mean `trace` and the thresholded `mask`; with
/// `raw_copy`, the band's part of the raw FIFO's newest slot (bytes), copies the newest
/// frame's blocks into it as the temporal pass reads them.
/// Compiled for AVX2+FMA too and chosen at run time: these loops are most of the work.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+fma", "x86_64+avx2+fma"))]
pub(super) fn run_band<'a, 'b>(
    ctx: &BandContext<'a>,
    y0: usize,
    slot: &mut [f32],
    trace: TraceRows<'b>,
    mask_bits: &mut [u64],
    s: &mut BandScratch,
    raw_copy: Option<&mut [u8]>,
) {
    if multiversion::target::target_cfg_f!(target_feature = "fma") {
        band_impl::<true>(ctx, y0, slot, trace, mask_bits, s, raw_copy);
    } else {
        band_impl::<false>(ctx, y0, slot, trace, mask_bits, s, raw_copy);
    }
}

/// Computes the energy rows up to and including `upto` of one tile, and the horizontal-pass
/// rows they need; `done` = (next horizontal row, next energy row). A function, not a
/// closure: closures do not inherit the target features of the multiversioned caller.
#[inline(always)]
fn ensure_energy<const FMA: bool>(
    ctx: &BandContext<'_>,
    t: &TileColumns,
    done: &mut (usize, usize),
    upto: usize,
    s: &mut BandScratch,
    mut raw_copy: Option<&mut (&mut [u8], usize)>,
) {
    let (h, w) = (ctx.h, ctx.w);
    let n_ds = ctx.px.len();
    let hs = n_ds / 2;
    let e_ring = ctx.n_as + 1;
    let stride = s.stride;
    let (mut next_h, mut next_e) = *done;
    while next_e <= upto {
        let need_h = (next_e + hs).min(h - 1);
        while next_h <= need_h {
            // The FIFO's frames in the tile's block; with `raw_copy` the newest is still the
            // caller's (row-major), copied into its block below.
            let off = t.raw.offset + (next_h - t.raw.y_lo) * t.raw.pitch();
            let off_newest = if raw_copy.is_some() {
                next_h * w + t.dx0
            } else {
                off
            };
            // D1, D2 with replicated margins at the frame's edges, so the horizontal passes
            // need no edge cases.
            let (d1, d2) = (&mut s.d1[t.lp..t.lp + t.nd], &mut s.d2[t.lp..t.lp + t.nd]);
            let offs = (off, off_newest);
            let copy = raw_copy.as_deref_mut();
            dispatch!(ctx.raw, f => temporal_and_copy::<FMA, _>(ctx, &f, offs, d1, d2, copy));
            pad_row(&mut s.d1[..t.pe + 2 * hs], t.lp, t.nd);
            pad_row(&mut s.d2[..t.pe + 2 * hs], t.lp, t.nd);
            let o = (next_h % n_ds) * 3 * stride;
            let out = &mut s.h3[o..o + 3 * t.pe];
            let (d1, d2) = (&s.d1[..t.pe + LANES], &s.d2[..t.pe + LANES]);
            match n_ds {
                3 => horizontal_blocks::<FMA, 3>(d1, d2, ctx.dx, ctx.px, out),
                5 => horizontal_blocks::<FMA, 5>(d1, d2, ctx.dx, ctx.px, out),
                _ => horizontal_blocks::<FMA, 7>(d1, d2, ctx.dx, ctx.px, out),
            }
            next_h += 1;
        }
        // I_xt = p_y (d_x D1), I_yt = d_y (p_x D1), I_tt = p_y (p_x D2).
        let taps: [usize; MAX_NDT] = std::array::from_fn(|j| {
            let y = (next_e + j).saturating_sub(hs).min(h - 1);
            (y % n_ds) * 3 * stride
        });
        let o = (next_e % e_ring) * stride;
        let out = &mut s.energy[o..o + t.pe];
        s.energy_max[next_e % e_ring] = match n_ds {
            3 => vertical_energy::<FMA, 3>(&s.h3, &taps, ctx.px, ctx.dx, out),
            5 => vertical_energy::<FMA, 5>(&s.h3, &taps, ctx.px, ctx.dx, out),
            _ => vertical_energy::<FMA, 7>(&s.h3, &taps, ctx.px, ctx.dx, out),
        };
        next_e += 1;
    }
    *done = (next_h, next_e);
}

/// The body of [`run_band`], with `a * b + c` fused when `FMA`: the band's column tiles in
/// turn.
#[inline(always)]
fn band_impl<const FMA: bool>(
    ctx: &BandContext<'_>,
    y0: usize,
    slot: &mut [f32],
    (trace, mut trace_out): TraceRows<'_>,
    mask_bits: &mut [u64],
    s: &mut BandScratch,
    mut raw_copy: Option<&mut [u8]>,
) {
    let hs = ctx.px.len() / 2;
    let r = ctx.n_as / 2;
    let blocks = ctx
        .raw_layout
        .blocks
        .get(y0 / ctx.band_rows)
        .map_or(&[][..], |b| &b[..]);
    if ctx.first {
        s.mean_bound
            .reset(ctx.tiles.len() * (slot.len() / ctx.w), ctx.n_at);
    }
    for (tile, (&(x0, x1), &raw)) in ctx.tiles.iter().zip(blocks).enumerate() {
        let t = TileColumns {
            raw,
            ..TileColumns::new(x0, x1, ctx.w, r, hs)
        };
        tile_impl::<FMA>(
            ctx,
            (tile, &t),
            y0,
            slot,
            (trace, trace_out.as_deref_mut()),
            s,
            (&mut *mask_bits, raw_copy.as_deref_mut()),
        );
    }
}

/// One tile of a band.
///
/// Rows stream top-down through two small rings, so every intermediate row is computed once
/// per tile and stays in cache: the horizontal passes of the last n_ds rows, and the energy
/// rows of the last W + 1 rows for the running vertical box sum.
#[inline(always)]
fn tile_impl<const FMA: bool>(
    ctx: &BandContext<'_>,
    (tile, t): (usize, &TileColumns),
    y0: usize,
    slot: &mut [f32],
    (trace, mut trace_out): TraceRows<'_>,
    s: &mut BandScratch,
    (mask_bits, raw_copy): (&mut [u64], Option<&mut [u8]>),
) {
    let (h, w) = (ctx.h, ctx.w);
    let words = packed_words(w);
    let rows = slot.len() / w;
    let n_ds = ctx.px.len();
    let hs = n_ds / 2;
    let r = ctx.n_as / 2;
    let e_ring = 2 * r + 2;
    let stride = s.stride;
    let tw = t.x1 - t.x0;
    let clamp = |y: isize| -> usize { y.clamp(0, h as isize - 1) as usize };
    // Next horizontal-pass row and next energy row to compute.
    let e_first = y0.saturating_sub(r);
    let mut rows_done = (e_first.saturating_sub(hs), e_first);
    let e_row = |y: isize| -> usize { (clamp(y) % e_ring) * stride };
    let band_base = (y0 / ctx.band_rows) * ctx.raw_layout.part;
    let mut copy = raw_copy.map(|c| (c, band_base));
    ensure_energy::<FMA>(
        ctx,
        t,
        &mut rows_done,
        (y0 + r).min(h - 1),
        s,
        copy.as_mut(),
    );
    // col_sum[j] is the vertical box sum of column x0 - r + j: the energy columns from `cl`
    // on, replicated past the frame's edges for the horizontal box. The running update runs
    // over the energy rows' whole blocks (`pe`); the columns past `ne` are overwritten by
    // the replication before every use.
    let cl = r - (t.x0 - t.ex0);
    // Taken out of the scratch (no allocation) while ensure_energy borrows the rest.
    let mut col_sum = std::mem::take(&mut s.col_sum);
    let mut groups = std::mem::take(&mut s.box_groups);
    col_sum.fill(0.0);
    // The running vertical box sum's error bound (`col_sum_is_exact_enough`): updates
    // since its last fresh sum, and the largest energy summed since.
    let mut col_updates = 0u32;
    let mut col_since = fresh_col_sum(&mut col_sum[cl..cl + t.pe], s, y0, (r, h, e_ring));
    for i in 0..rows {
        let y = (y0 + i) as isize;
        if let Some(out) = trace_out.as_deref() {
            if i + PREFETCH_ROWS < rows {
                let o = (i + PREFETCH_ROWS) * w + t.x0;
                prefetch(&out[o..o + tw]);
            }
        }
        if i > 0 {
            ensure_energy::<FMA>(
                ctx,
                t,
                &mut rows_done,
                clamp(y + r as isize),
                s,
                copy.as_mut(),
            );
            let add = clamp(y + r as isize) % e_ring;
            let window = (-(r as isize)..=r as isize)
                .map(|j| s.energy_max[clamp(y + j) % e_ring])
                .fold(0, u32::max);
            let since = col_since.max(s.energy_max[add]);
            if col_sum_is_exact_enough(ctx.n_as, col_updates, since, window) {
                let (add, sub) = (add * stride, e_row(y - r as isize - 1));
                for ((c, &a), &b) in col_sum[cl..cl + t.pe]
                    .iter_mut()
                    .zip(&s.energy[add..add + t.pe])
                    .zip(&s.energy[sub..sub + t.pe])
                {
                    *c += a - b;
                }
                (col_since, col_updates) = (since, col_updates + 1);
            } else {
                let c = &mut col_sum[cl..cl + t.pe];
                c.fill(0.0);
                col_since = fresh_col_sum(c, s, y0 + i, (r, h, e_ring));
                col_updates = 0;
            }
        }
        let padded = &mut col_sum[..tw + 2 * r];
        pad_row(padded, cl, t.ne);
        // Horizontal box (times 1/W^2: the W x W average), then the temporal mean
        // (running, or exact when its error bound asks for it) and the threshold T.
        let row = i * w + t.x0..i * w + t.x1;
        let tile_row = tile_row_offset(t.x0, tw, rows, i);
        let tile_row = tile_row..tile_row + tw;
        let (slot_row, trace_row) = (&mut slot[tile_row.clone()], &mut trace[tile_row]);
        let bound_row = tile * rows + i;
        let exact = !mean_is_exact_enough(ctx, &s.mean_bound, bound_row);
        let fused = if exact {
            None
        } else {
            box_update(
                padded,
                ctx.inv_box_area,
                ctx.inv_n_at,
                &mut groups,
                (&mut *slot_row, &mut *trace_row),
                trace_out.as_deref_mut().map(|o| &mut o[row.clone()]),
            )
        };
        let new_max = if let Some(m) = fused {
            m
        } else {
            let row_a = &mut s.row_a[..tw];
            box_row(padded, ctx.inv_box_area, &mut groups, row_a);
            let new_max = row_a.iter().fold(0, |m, &v| m.max(magnitude(v)));
            if exact {
                let off = y0 * w + tile_row_offset(t.x0, tw, rows, i);
                trace_row.copy_from_slice(row_a);
                for other in ctx.others.0.iter().chain(ctx.others.1) {
                    for (t, &v) in trace_row.iter_mut().zip(&other[off..off + tw]) {
                        *t += v;
                    }
                }
                for ((t, e), &new) in trace_row.iter_mut().zip(slot_row.iter_mut()).zip(&*row_a) {
                    *t *= ctx.inv_n_at;
                    *e = new;
                }
            } else {
                for ((t, e), &new) in trace_row.iter_mut().zip(slot_row.iter_mut()).zip(&*row_a) {
                    *t += (new - *e) * ctx.inv_n_at;
                    *e = new;
                }
            }
            if let Some(out) = trace_out.as_deref_mut() {
                out[row].copy_from_slice(trace_row);
            }
            new_max
        };
        record_mean(ctx, &mut s.mean_bound, bound_row, new_max, exact);
        threshold_row(
            trace_row,
            ctx.threshold,
            &mut mask_bits[i * words + t.x0 / 64..(i + 1) * words],
        );
    }
    s.col_sum = col_sum;
    s.box_groups = groups;
}

/// Sums the `2r + 1` energy rows of the box around row `y` into `c` (zeroed), in order from
/// the top (`(r, h, e_ring)`: the box's half side, the frame's height, the energy ring's
/// rows); returns the rows' largest [`magnitude`], the error bound's `since`.
#[inline(always)]
fn fresh_col_sum(
    c: &mut [f32],
    s: &BandScratch,
    y: usize,
    (r, h, e_ring): (usize, usize, usize),
) -> u32 {
    let (mut since, n) = (0, c.len());
    for j in -(r as isize)..=r as isize {
        let row = (y as isize + j).clamp(0, h as isize - 1) as usize % e_ring;
        let o = row * s.stride;
        for (c, &v) in c.iter_mut().zip(&s.energy[o..o + n]) {
            *c += v;
        }
        since = since.max(s.energy_max[row]);
    }
    since
}

/// `out[x] = scale * sum(padded[x..x + W])` with `W = padded.len() - out.len() + 1`: for W
/// a multiple of 3 as sums of three neighbours first, then W / 3 of those (9 taps cost 4
/// adds instead of 9 multiply-adds); `groups` is scratch at least `padded.len()` long.
#[inline(always)]
fn box_row(padded: &[f32], scale: f32, groups: &mut [f32], out: &mut [f32]) {
    let n = out.len();
    let width = padded.len() + 1 - n;
    let (src, step) = if width.is_multiple_of(3) {
        (&*group_sums(padded, groups), 3)
    } else {
        (padded, 1)
    };
    let terms = width / step;
    if n < LANES {
        for (x, o) in out.iter_mut().enumerate() {
            *o = (0..terms).map(|j| src[x + j * step]).sum::<f32>() * scale;
        }
        return;
    }
    // The usual counts as constants: inlined, box_sums then unrolls its window without
    // bounds checks.
    match (terms, step) {
        (3, 3) => box_sums(src, 3, 3, scale, out),
        (5, 3) => box_sums(src, 5, 3, scale, out),
        (1, 3) => box_sums(src, 1, 3, scale, out),
        (2, 3) => box_sums(src, 2, 3, scale, out),
        (4, 3) => box_sums(src, 4, 3, scale, out),
        (3, 1) => box_sums(src, 3, 1, scale, out),
        (5, 1) => box_sums(src, 5, 1, scale, out),
        (7, 1) => box_sums(src, 7, 1, scale, out),
        _ => box_sums(src, terms, step, scale, out),
    }
}

/// `out[x] = scale * sum_j src[x + j * step]` for `j < terms`, in blocks (`out.len() >=
/// LANES`).
#[inline(always)]
fn box_sums(src: &[f32], terms: usize, step: usize, scale: f32, out: &mut [f32]) {
    let n = out.len();
    let src = &src[..n + (terms - 1) * step];
    for x0 in block_starts(n) {
        let mut acc = [0.0f32; LANES];
        for j in 0..terms {
            let v = &src[x0 + j * step..x0 + j * step + LANES];
            for l in 0..LANES {
                acc[l] += v[l];
            }
        }
        for (o, a) in out[x0..x0 + LANES].iter_mut().zip(acc) {
            *o = a * scale;
        }
    }
}

/// Rows ahead of the one being computed whose part of the result's trace is prefetched.
const PREFETCH_ROWS: usize = 2;

/// Asks the cache for every line of `data`, a hint that loads nothing into registers.
///
/// The update writes the result's trace (row-major, the caller's layout) tile row by tile
/// row: 1 KiB pieces a frame width apart, which the hardware prefetcher follows badly, and
/// each write first reads its line. Prefetching them two rows ahead overlaps that wait with
/// the energy passes.
#[inline(always)]
#[allow(unsafe_code)]
fn prefetch(data: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    for j in (0..data.len()).step_by(16) {
        // SAFETY: a prefetch never faults and changes no memory; `j` is in bounds anyway.
        unsafe {
            core::arch::x86_64::_mm_prefetch::<{ core::arch::x86_64::_MM_HINT_T0 }>(
                data.as_ptr().add(j).cast(),
            )
        };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = data;
}

/// The horizontal box of [`box_row`] for the usual W = 9 (sums of three, three of them)
/// fused with the running temporal mean: `trace += (new - slot) / n_at`, `slot = new`, and
/// the trace copied to `out` as well; one pass instead of three over the row. Returns the
/// largest [`magnitude`] of the new values, or `None`, having done nothing, for other W
/// (the caller then takes the separate steps).
#[inline(always)]
fn box_update(
    padded: &[f32],
    scale: f32,
    inv_n_at: f32,
    groups: &mut [f32],
    (slot, trace): (&mut [f32], &mut [f32]),
    out: Option<&mut [f32]>,
) -> Option<u32> {
    let n = trace.len();
    if padded.len() + 1 - n != 9 || n < LANES {
        return None;
    }
    let g = &*group_sums(padded, groups);
    Some(match out {
        Some(out) => update_blocks::<true>(g, scale, inv_n_at, slot, trace, &mut out[..n]),
        None => update_blocks::<false>(g, scale, inv_n_at, slot, trace, &mut []),
    })
}

/// The second stage of [`box_update`]: `new = scale * (g[x] + g[x + 3] + g[x + 6])` and
/// the trace update, whole blocks and then the tail one pixel at a time (the update is not
/// idempotent, so blocks cannot overlap); returns the largest [`magnitude`] of `new`.
#[inline(always)]
fn update_blocks<const OUT: bool>(
    g: &[f32],
    scale: f32,
    inv_n_at: f32,
    slot: &mut [f32],
    trace: &mut [f32],
    out: &mut [f32],
) -> u32 {
    let n = trace.len();
    let slot = &mut slot[..n];
    let full = n / LANES * LANES;
    let blocks = slot
        .chunks_exact_mut(LANES)
        .zip(trace.chunks_exact_mut(LANES));
    let mut mx = [0u32; LANES];
    if OUT {
        for (b, ((sb, tb), ob)) in blocks.zip(out.chunks_exact_mut(LANES)).enumerate() {
            update_block(&g[b * LANES..], scale, inv_n_at, (sb, tb), &mut mx);
            ob.copy_from_slice(tb);
        }
    } else {
        for (b, (sb, tb)) in blocks.enumerate() {
            update_block(&g[b * LANES..], scale, inv_n_at, (sb, tb), &mut mx);
        }
    }
    let mut m = mx.into_iter().fold(0, u32::max);
    for x in full..n {
        let new = (g[x] + g[x + 3] + g[x + 6]) * scale;
        trace[x] += (new - slot[x]) * inv_n_at;
        slot[x] = new;
        m = m.max(magnitude(new));
        if OUT {
            out[x] = trace[x];
        }
    }
    m
}

/// One block of [`update_blocks`], `g` starting at the block; `mx` takes the lanes'
/// largest [`magnitude`]s of `new`. One fixed window of the group sums, so that the three
/// offset reads need no bounds checks; a function, not a closure, so that it inherits the
/// caller's target features.
#[inline(always)]
fn update_block(
    g: &[f32],
    scale: f32,
    inv_n_at: f32,
    (sb, tb): (&mut [f32], &mut [f32]),
    mx: &mut [u32; LANES],
) {
    let Some(Ok(win)) = g.get(..LANES + 6).map(<&[f32; LANES + 6]>::try_from) else {
        return;
    };
    let (g0, g1, g2) = (&win[..LANES], &win[3..3 + LANES], &win[6..]);
    for l in 0..LANES {
        let new = (g0[l] + g1[l] + g2[l]) * scale;
        tb[l] += (new - sb[l]) * inv_n_at;
        sb[l] = new;
        mx[l] = mx[l].max(magnitude(new));
    }
}

/// `groups[x] = padded[x] + padded[x + 1] + padded[x + 2]`, the first stage of the
/// horizontal box; returns the `padded.len() - 2` sums.
#[inline(always)]
fn group_sums<'g>(padded: &[f32], groups: &'g mut [f32]) -> &'g mut [f32] {
    let g = &mut groups[..padded.len() - 2];
    if g.len() < LANES {
        for (x, v) in g.iter_mut().enumerate() {
            *v = padded[x] + padded[x + 1] + padded[x + 2];
        }
        return g;
    }
    // Whole blocks counted from the length and one fixed window each, so that LLVM drops
    // the per-block bounds checks; then one block ending at the end, overlapping the last
    // one.
    let n = g.len();
    for blk in 0..n / LANES {
        group_block(padded, blk * LANES, g);
    }
    if !n.is_multiple_of(LANES) {
        group_block(padded, n - LANES, g);
    }
    g
}

/// One block of [`group_sums`] at `x0`. A function, not a closure, so that it inherits the
/// caller's target features.
#[inline(always)]
fn group_block(padded: &[f32], x0: usize, g: &mut [f32]) {
    let (Some(Ok(win)), Some(Ok(out))) = (
        padded
            .get(x0..x0 + LANES + 2)
            .map(<&[f32; LANES + 2]>::try_from),
        g.get_mut(x0..x0 + LANES).map(<&mut [f32; LANES]>::try_from),
    ) else {
        return;
    };
    for l in 0..LANES {
        out[l] = win[l] + win[l + 1] + win[l + 2];
    }
}

/// Starts of [`LANES`]-wide blocks covering `0..n` (`n >= LANES`), the last one overlapping
/// its predecessor: the loops that use it only write what they compute from their inputs, so
/// the overlap is harmless, and there is no scalar tail (a tile's row is rarely a multiple
/// of LANES).
#[inline(always)]
fn block_starts(n: usize) -> impl Iterator<Item = usize> {
    let last = n - LANES;
    (0..n).step_by(LANES).map(move |x| x.min(last))
}

/// Packs `trace > threshold` of one row into bits (bit `x % 64` of word `x / 64`, the bits
/// past the row's end clear); whole words through fixed-size arrays, which vectorise.
#[inline(always)]
pub(super) fn threshold_row(trace: &[f32], threshold: f32, bits: &mut [u64]) {
    let mut chunks = trace.chunks_exact(64);
    for (chunk, word) in (&mut chunks).zip(bits.iter_mut()) {
        if let Ok(c) = <&[f32; 64]>::try_from(chunk) {
            let mut w = 0u64;
            for (j, &t) in c.iter().enumerate() {
                w |= u64::from(t > threshold) << j;
            }
            *word = w;
        }
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        if let Some(word) = bits.get_mut(trace.len() / 64) {
            *word = rest
                .iter()
                .enumerate()
                .fold(0u64, |w, (j, &t)| w | (u64::from(t > threshold) << j));
        }
    }
}
