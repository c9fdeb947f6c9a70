//! Memory layout of the detector: the raw FIFO (a ring of the last n_dt frames in their own
//! pixel type), its tile-by-tile frame layout, the band and column-tile geometry and the
//! per-band scratch rings. No arithmetic on pixels here: that is `kernels.rs`.

use std::marker::PhantomData;

use ndarray::ArrayView2;

use crate::aligned::AlignedBuf;
use crate::dispatch;
use crate::frame::{FrameView, Pixel, PixelType, Pixels, StorageOf};
use crate::morphology::packed_words;

/// Rows per band of the spatial passes: one band per 128 rows, between 4 and 16 bands (a
/// band's first `W / 2 + n_ds / 2` rows are computed twice, so few, tall bands waste less;
/// four or more keep a few cores busy), and at least 16 rows. It depends on the frame size
/// only, so the results are the same bits for any thread count.
pub(super) fn band_rows(height: usize) -> usize {
    let bands = (height / 128).clamp(4, 16);
    height.div_ceil(bands).max(16)
}

/// Pixels per block of the interleaved horizontal-pass rows: one AVX-512 register of f32.
pub(super) const LANES: usize = 16;

/// Target tile width in 64-pixel words: 256 pixels keep a tile's rings (n_ds interleaved
/// horizontal-pass rows, W + 1 energy rows) near 25 KiB, within L1.
const TILE_WORDS: usize = 4;

/// Row length rounded up to whole [`LANES`] blocks.
pub(super) fn padded_width(w: usize) -> usize {
    w.div_ceil(LANES) * LANES
}

/// Longest temporal derivative filter (n_dt).
pub(super) const MAX_NDT: usize = 7;

/// Scratch of one row band (allocated once per frame size), and the error bound of its
/// running temporal mean.
#[derive(Debug, Default, Clone)]
pub(super) struct BandScratch {
    /// Temporal derivatives of one row: d_t * I and d2_t * I.
    pub(super) d1: AlignedBuf<f32>,
    pub(super) d2: AlignedBuf<f32>,
    /// Ring of the last n_ds horizontal-pass rows, the three passes d_x(D1), p_x(D1) and
    /// p_x(D2) interleaved in blocks of [`LANES`] pixels (see `kernels::horizontal_blocks`).
    pub(super) h3: AlignedBuf<f32>,
    /// Ring of the last W + 1 energy rows `I_xt^2 + I_yt^2 + I_tt^2`, each `stride` long.
    pub(super) energy: AlignedBuf<f32>,
    /// The horizontal box of one tile row where it is not fused with the temporal mean
    /// (W other than 9, and the exact recompute).
    pub(super) row_a: AlignedBuf<f32>,
    /// Row stride of `energy` and (times 3) of `h3`: the widest tile's padded energy width.
    pub(super) stride: usize,
    /// Running vertical box sum.
    pub(super) col_sum: AlignedBuf<f32>,
    /// Sums of three neighbours of `col_sum`, the first stage of the horizontal box.
    pub(super) box_groups: AlignedBuf<f32>,
    /// Largest magnitude (`kernels::magnitude`) of each row of the `energy` ring, for the
    /// error bound of the running vertical box sum.
    pub(super) energy_max: Vec<u32>,
    /// The error bound of the band's running temporal mean; unlike the rest of the scratch
    /// it lives from frame to frame.
    pub(super) mean_bound: MeanBound,
}

/// What the error bound of a band's running temporal mean needs, per tile row (index
/// `tile * rows + row`): the proof is at `kernels::mean_is_exact_enough`. Sized and
/// cleared by the kernels on a stream's first frame (the FIFO is then all zeros, the mean
/// exact).
#[derive(Debug, Default, Clone)]
pub(super) struct MeanBound {
    /// Largest magnitude of each energy FIFO slot's row, `n_at` per tile row.
    pub(super) slot_max: Vec<u32>,
    /// Largest magnitude in the FIFO at the last exact mean or added since.
    pub(super) since: Vec<u32>,
    /// Running updates since the last exact mean.
    pub(super) updates: Vec<u32>,
}

impl MeanBound {
    /// `tile_rows` tile rows, all exact, over an all-zero FIFO of `n_at` slots (keeps the
    /// allocation).
    pub(super) fn reset(&mut self, tile_rows: usize, n_at: usize) {
        for v in [&mut self.slot_max, &mut self.since, &mut self.updates] {
            v.clear();
        }
        self.slot_max.resize(tile_rows * n_at, 0);
        self.since.resize(tile_rows, 0);
        self.updates.resize(tile_rows, 0);
    }
}

impl BandScratch {
    /// Scratch for tiles at most `widest` columns wide, with energy rows `stride` apart, an
    /// `n_ds`-tap spatial filter and a `2 r + 1` box.
    pub(super) fn new(stride: usize, widest: usize, n_ds: usize, r: usize) -> Self {
        let e_ring = 2 * r + 2;
        BandScratch {
            d1: AlignedBuf::new(stride + 2 * (n_ds / 2) + LANES, 0.0),
            d2: AlignedBuf::new(stride + 2 * (n_ds / 2) + LANES, 0.0),
            h3: AlignedBuf::new(n_ds * 3 * stride, 0.0),
            energy: AlignedBuf::new(e_ring * stride, 0.0),
            row_a: AlignedBuf::new(widest, 0.0),
            col_sum: AlignedBuf::new(stride + 2 * r, 0.0),
            box_groups: AlignedBuf::new(widest + 2 * r, 0.0),
            energy_max: vec![0; e_ring],
            mean_bound: MeanBound::default(),
            stride,
        }
    }
}

/// Storage family of the raw FIFO: its n_dt slots, in the input's own type.
#[derive(Debug, Clone, Copy)]
pub(super) struct Slots;

impl<T: Pixel> StorageOf<T> for Slots {
    type Of = Vec<AlignedBuf<T>>;
}

/// Storage family of the raw frames in time order (the first n_dt entries are used).
#[derive(Debug, Clone, Copy)]
pub(super) struct Window<'a>(PhantomData<&'a ()>);

impl<'a, T: Pixel> StorageOf<T> for Window<'a> {
    type Of = [&'a [T]; MAX_NDT];
}

/// FIFO of the last n_dt raw frames, kept in the input's own type (a quarter of the memory
/// traffic of f32 for 8-bit video), each frame in [`RawLayout`]'s blocks.
pub(super) type RawRing = Pixels<Slots>;

/// Borrowed raw frames in time order (the first n_dt entries are used).
pub(super) type RawFrames<'a> = Pixels<Window<'a>>;

impl RawRing {
    /// `n` zeroed slots of `len` values of `pixel_type`.
    pub(super) fn new(pixel_type: PixelType, n: usize, len: usize) -> Self {
        fn slots<T: Pixel>(n: usize, len: usize) -> RawRing {
            T::wrap((0..n).map(|_| AlignedBuf::new(len, T::zeroed())).collect())
        }
        match pixel_type {
            PixelType::U8 => slots::<u8>(n, len),
            PixelType::U16 => slots::<u16>(n, len),
            PixelType::F32 => slots::<f32>(n, len),
        }
    }

    /// Writes `frame` into `slot`, block by block; returns false if the types differ
    /// (checked earlier).
    pub(super) fn write(&mut self, slot: usize, frame: &FrameView<'_>, layout: &RawLayout) -> bool {
        fn copy<T: Copy>(src: &ArrayView2<'_, T>, dst: &mut [T], layout: &RawLayout) {
            for blk in layout.blocks.iter().flatten() {
                for (j, y) in (blk.y_lo..blk.y_lo + blk.n_rows).enumerate() {
                    let o = blk.offset + j * blk.pitch();
                    let row = src.row(y);
                    let row = row.slice(ndarray::s![blk.dx0..blk.dx0 + blk.nd]);
                    let dst = &mut dst[o..o + blk.nd];
                    match row.as_slice() {
                        Some(r) => dst.copy_from_slice(r),
                        None => dst.iter_mut().zip(row.iter()).for_each(|(d, &v)| *d = v),
                    }
                }
            }
        }
        dispatch!(zip (self, frame), (r, a) => {
            copy(a, &mut r[slot], layout);
            true
        }, else false)
    }

    /// Copies slot `src` into slot `dst` (replication padding).
    pub(super) fn replicate(&mut self, src: usize, dst: usize) {
        fn copy<T: Copy>(r: &mut [AlignedBuf<T>], src: usize, dst: usize) {
            if src == dst {
                return;
            }
            let (a, b) = r.split_at_mut(src.max(dst));
            if src < dst {
                b[0].copy_from_slice(&a[src]);
            } else {
                a[dst].copy_from_slice(&b[0]);
            }
        }
        dispatch!(self, r => copy(r, src, dst))
    }

    /// The n frames in time order, oldest first (`first` = slot of the oldest).
    pub(super) fn ordered(&self, first: usize) -> RawFrames<'_> {
        fn order<T>(r: &[AlignedBuf<T>], first: usize) -> [&[T]; MAX_NDT] {
            let n = r.len();
            std::array::from_fn(|k| {
                if k < n {
                    &r[(first + k) % n][..]
                } else {
                    &[][..]
                }
            })
        }
        dispatch!(map self, r => order(r, first))
    }

    /// Like [`ordered`](RawRing::ordered) with `frame` (contiguous, row-major, the ring's
    /// type) as the newest frame instead of slot `(first + n - 1) % n`, which is handed out
    /// as bytes for the bands to copy `frame` into (each its own blocks, row by row as the
    /// temporal pass reads them, rather than a serial copy beforehand). `None` if `frame`
    /// is not contiguous or of another type.
    pub(super) fn ordered_with_new<'a>(
        &'a mut self,
        first: usize,
        frame: &'a FrameView<'_>,
    ) -> Option<(RawFrames<'a>, &'a mut [u8])> {
        fn split<'a, T: Pixel>(
            r: &'a mut [AlignedBuf<T>],
            first: usize,
            new: &'a [T],
        ) -> (RawFrames<'a>, &'a mut [u8]) {
            let n = r.len();
            let newest = (first + n - 1) % n;
            let mut frames: [&[T]; MAX_NDT] = [&[]; MAX_NDT];
            let mut slot: &mut [T] = &mut [];
            for (i, v) in r.iter_mut().enumerate() {
                if i == newest {
                    slot = &mut v[..];
                } else {
                    frames[(i + n - first) % n] = &v[..];
                }
            }
            frames[n - 1] = new;
            (T::wrap(frames), bytemuck::cast_slice_mut(slot))
        }
        dispatch!(zip (self, frame), (r, a) => Some(split(r, first, a.to_slice()?)), else None)
    }
}

/// Where one tile of one band finds its raw frames in the FIFO: rows `y_lo..y_lo + n_rows`
/// of the columns `dx0..dx0 + nd` that its temporal pass reads (halos included), one row
/// after the other from `offset` on, [`pitch`](RawBlock::pitch) apart.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RawBlock {
    pub(super) y_lo: usize,
    pub(super) n_rows: usize,
    pub(super) dx0: usize,
    pub(super) nd: usize,
    pub(super) offset: usize,
}

impl RawBlock {
    /// Values from one row's start to the next: `nd` rounded up to whole [`LANES`], so that
    /// with the slot's start on a cache line the temporal pass's loads never straddle two.
    pub(super) fn pitch(&self) -> usize {
        padded_width(self.nd)
    }
}

/// The raw FIFO's frame layout: a block per band and tile ([`RawBlock`]), band after band,
/// each band's blocks within its own `part` values. A tile's rows are then one run in
/// memory, which the hardware prefetcher follows (row-major, they would be pieces a frame
/// width apart); the halos the neighbours share are stored in both, about a seventh more
/// memory.
#[derive(Debug, Clone, Default)]
pub(super) struct RawLayout {
    /// `blocks[band][tile]`.
    pub(super) blocks: Vec<Vec<RawBlock>>,
    /// Values per band (the largest band's blocks; each band's part starts at a multiple).
    pub(super) part: usize,
}

impl RawLayout {
    pub(super) fn new(
        h: usize,
        w: usize,
        band_rows: usize,
        tiles: &[(usize, usize)],
        r: usize,
        hs: usize,
    ) -> Self {
        let n_bands = h.div_ceil(band_rows);
        let halo = r + hs;
        let mut blocks: Vec<Vec<RawBlock>> = (0..n_bands)
            .map(|b| {
                let y0 = b * band_rows;
                let y1 = (y0 + band_rows).min(h);
                let y_lo = y0.saturating_sub(halo);
                let n_rows = (y1 + halo).min(h) - y_lo;
                let mut offset = 0;
                tiles
                    .iter()
                    .map(|&(x0, x1)| {
                        let t = TileColumns::new(x0, x1, w, r, hs);
                        let blk = RawBlock {
                            y_lo,
                            n_rows,
                            dx0: t.dx0,
                            nd: t.nd,
                            offset,
                        };
                        offset += n_rows * blk.pitch();
                        blk
                    })
                    .collect()
            })
            .collect();
        let part = blocks
            .iter()
            .map(|b| b.iter().map(|k| k.n_rows * k.pitch()).sum::<usize>())
            .max()
            .unwrap_or(0);
        for (i, band) in blocks.iter_mut().enumerate() {
            band.iter_mut().for_each(|k| k.offset += i * part);
        }
        RawLayout { blocks, part }
    }

    /// Values of one frame.
    pub(super) fn len(&self) -> usize {
        self.blocks.len() * self.part
    }
}

/// Where row `i` of the tile starting at column `x0`, `tw` wide, lies in a band's part of
/// the energy FIFO and the running trace, `rows` rows high: band-tile order, each tile's
/// rows one after the other. The tiles' rows then stream from memory as one run, which the
/// hardware prefetcher follows (row-major, they would be 1 KiB pieces a frame width apart).
pub(super) fn tile_row_offset(x0: usize, tw: usize, rows: usize, i: usize) -> usize {
    x0 * rows + i * tw
}

/// Columns of one tile: the band is computed tile by tile, so that the rings of the
/// horizontal-pass and energy rows stay in L1 (whole-row rings at 640 wide would spill to
/// L2).
#[derive(Debug, Clone, Copy)]
pub(super) struct TileColumns {
    /// The tile's output columns `x0..x1`.
    pub(super) x0: usize,
    pub(super) x1: usize,
    /// Energy columns `ex0..ex0 + ne` (the box average's reach, clipped to the frame),
    /// `pe` = `ne` rounded up to whole blocks.
    pub(super) ex0: usize,
    pub(super) ne: usize,
    pub(super) pe: usize,
    /// Temporal-derivative columns `dx0..dx0 + nd`, stored from `lp` on in `d1` and `d2`.
    pub(super) dx0: usize,
    pub(super) nd: usize,
    pub(super) lp: usize,
    /// The tile's raw frames in the FIFO (the same columns).
    pub(super) raw: RawBlock,
}

impl TileColumns {
    pub(super) fn new(x0: usize, x1: usize, w: usize, r: usize, hs: usize) -> Self {
        let ex0 = x0.saturating_sub(r);
        let ex1 = (x1 + r).min(w);
        let dx0 = ex0.saturating_sub(hs);
        let dx1 = (ex1 + hs).min(w);
        TileColumns {
            x0,
            x1,
            ex0,
            ne: ex1 - ex0,
            pe: padded_width(ex1 - ex0),
            dx0,
            nd: dx1 - dx0,
            lp: hs - (ex0 - dx0),
            raw: RawBlock::default(),
        }
    }
}

/// Output-column tiles of a frame `w` wide: whole 64-pixel mask words (so that each tile
/// thresholds its own words), about [`TILE_WORDS`] words each, split evenly.
pub(super) fn column_tiles(w: usize) -> Vec<(usize, usize)> {
    let words = packed_words(w);
    let n = words.div_ceil(TILE_WORDS).max(1);
    (0..n)
        .map(|i| ((i * words / n) * 64, ((i + 1) * words / n * 64).min(w)))
        .filter(|(a, b)| a < b)
        .collect()
}
