//! The flux tensor motion detector (Section II-B/C): streaming `trace(J_F)` and the motion
//! mask `FGM`.
//!
//! `trace(J_F) = avg over the W x W x n_at window of I_xt^2 + I_yt^2 + I_tt^2` (eqs. 11, 13),
//! with `I_xt = d_t * d_x * p_y * I`, `I_yt = d_t * p_x * d_y * I`, `I_tt = d2_t * p_x * p_y * I`
//! (`p` smoothing, `d` derivative, `d2` second derivative; see [`crate::filters`]).
//!
//! The separable passes are linear, so their order is free. Unlike the paper's FIFO of
//! spatially filtered frames, we keep a FIFO of the `n_dt` raw frames and apply the temporal
//! derivatives first: one frame gives two temporal derivative images instead of three spatial
//! ones, and the spatial passes, the squares and the box average then run band by band on
//! rows that stay in cache. A second FIFO holds the `n_at` spatially averaged energies for the
//! temporal average.
//!
//! Stream semantics (ARCHITECTURE.md): the result for frame `t` is known once frame
//! `t + latency` has arrived, `latency = (n_dt - 1)/2 + (n_at - 1)/2`; the stream is padded at
//! both ends by replicating the first and last frame, so every input frame gets exactly one
//! result, in order; [`FluxTensor::flush`] returns the tail. Spatially, every 1-D pass
//! replicates the edge of its own input.

use ndarray::{Array2, Array3, ArrayView2, ArrayView3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::filters::{box_sum_row, correlate_row, weighted_sum_rows, Kernel};
use crate::frame::{FrameView, PixelType};
use crate::morphology::{close_square, fill_holes, remove_small_regions, MorphScratch};

/// Configuration of [`FluxTensor`]; `Default` holds the paper's values.
///
/// The threshold `T` is in squared input units per pixel per frame: `T = 4` is the paper's
/// value for 8-bit video. For other units scale it by the square of the gain: 16-bit thermal
/// whose useful range is `g` times wider than 8 bits wants `T = 4 g^2` (e.g. `4 * 256^2` for a
/// full 16-bit range, or `4 * (span / 255)^2` for a camera whose scene spans `span` counts);
/// float32 video scaled to `[0, 1]` wants `T = 4 / 255^2`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FluxConfig {
    /// n_ds: spatial derivative/smoothing filter length (3, 5 or 7).
    pub n_ds: usize,
    /// n_dt: temporal derivative filter length (3, 5 or 7).
    pub n_dt: usize,
    /// W = n_as: side of the spatial averaging window (odd).
    pub n_as: usize,
    /// n_at: length of the temporal averaging window (odd).
    pub n_at: usize,
    /// T: trace threshold (input units squared; 4 for 8-bit input).
    pub threshold: f32,
    /// Radius r of the square `(2r+1) x (2r+1)` closing that joins fragments; 0 disables it.
    pub closing_radius: usize,
    /// Whether holes inside motion blobs are filled.
    pub fill_holes: bool,
    /// Motion blobs (8-connected) smaller than this many pixels are removed; 0 keeps all.
    pub min_area: usize,
}

impl Default for FluxConfig {
    fn default() -> Self {
        FluxConfig {
            n_ds: 5,
            n_dt: 5,
            n_as: 9,
            n_at: 7,
            threshold: 4.0,
            closing_radius: 2,
            fill_holes: true,
            min_area: 20,
        }
    }
}

impl FluxConfig {
    /// Checks every field; the error names the field and the allowed values.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("n_ds", self.n_ds), ("n_dt", self.n_dt)] {
            if !matches!(v, 3 | 5 | 7) {
                return Err(Error::Config(format!("{name} must be 3, 5 or 7, got {v}")));
            }
        }
        for (name, v) in [("n_as", self.n_as), ("n_at", self.n_at)] {
            if v == 0 || v % 2 == 0 || v > 255 {
                return Err(Error::Config(format!(
                    "{name} must be an odd window length between 1 and 255, got {v}"
                )));
            }
        }
        if !self.threshold.is_finite() || self.threshold < 0.0 {
            return Err(Error::Config(format!(
                "threshold must be finite and >= 0, got {}",
                self.threshold
            )));
        }
        if self.closing_radius > 64 {
            return Err(Error::Config(format!(
                "closing_radius must be at most 64, got {}",
                self.closing_radius
            )));
        }
        Ok(())
    }

    /// Frames between an input and its result: `(n_dt - 1)/2 + (n_at - 1)/2`.
    pub fn latency(&self) -> usize {
        (self.n_dt - 1) / 2 + (self.n_at - 1) / 2
    }
}

/// One result of the detector, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct FluxFrame {
    /// 0-based index of the input frame this result describes.
    pub index: u64,
    /// `trace(J_F)`, `H x W`.
    pub trace: Array2<f32>,
    /// Motion mask `FGM`, `H x W`.
    pub mask: Array2<bool>,
}

/// One result of the detector, borrowed from the detector's buffers (valid until the next call).
#[derive(Debug, Clone, Copy)]
pub struct FluxFrameRef<'a> {
    /// 0-based index of the input frame this result describes.
    pub index: u64,
    /// `trace(J_F)`, `H x W`.
    pub trace: ArrayView2<'a, f32>,
    /// Motion mask `FGM`, `H x W`.
    pub mask: ArrayView2<'a, bool>,
}

impl FluxFrameRef<'_> {
    /// Copies the result into owned arrays.
    pub fn to_owned(&self) -> FluxFrame {
        FluxFrame {
            index: self.index,
            trace: self.trace.to_owned(),
            mask: self.mask.to_owned(),
        }
    }
}

/// Rows per band of the spatial passes: big enough to amortise the halo rows, small enough
/// that a band's intermediate rows stay in L2 at 1080p.
const BAND_ROWS: usize = 32;

/// Scratch of one row band (allocated once per frame size).
#[derive(Debug, Default, Clone)]
struct BandScratch {
    /// Temporal derivatives of one row: d_t * I and d2_t * I.
    d1: Vec<f32>,
    d2: Vec<f32>,
    /// Horizontal passes of the band's rows plus halo: d_x(D1), p_x(D1), p_x(D2).
    hx: Vec<f32>,
    hs1: Vec<f32>,
    hs2: Vec<f32>,
    /// Energy rows (after the vertical pass) summed horizontally over the box.
    energy_h: Vec<f32>,
    /// Per-row work rows.
    row_a: Vec<f32>,
    row_b: Vec<f32>,
    row_c: Vec<f32>,
    /// Running vertical box sum.
    col_sum: Vec<f32>,
}

/// Buffers that depend on the frame size.
#[derive(Debug, Clone)]
struct Buffers {
    height: usize,
    width: usize,
    pixel_type: PixelType,
    /// FIFO of the last n_dt raw frames as f32 (slot `raw_head` is the oldest).
    raw: Vec<Vec<f32>>,
    /// FIFO of the last n_at spatially averaged energies.
    energy: Vec<Vec<f32>>,
    bands: Vec<BandScratch>,
    trace: Vec<f32>,
    mask: Vec<bool>,
    morph: MorphScratch,
}

/// Streaming flux tensor motion detector (Section II).
///
/// Feed frames with [`push`](FluxTensor::push); each call returns the result for the frame
/// `latency` frames back (or nothing while the pipeline fills). [`flush`](FluxTensor::flush)
/// returns the remaining results and readies the detector for a new stream. Memory is
/// constant: two FIFOs and per-band scratch, allocated once for the frame size.
#[derive(Debug, Clone)]
pub struct FluxTensor {
    config: FluxConfig,
    dx: Kernel,
    px: Kernel,
    dt1: Kernel,
    dt2: Kernel,
    buffers: Option<Buffers>,
    /// Frames written into the raw FIFO, padding included.
    raw_count: usize,
    /// Energies written into the energy FIFO.
    energy_count: usize,
    /// Input frames accepted in this stream.
    frames_in: u64,
    /// Results produced in this stream.
    frames_out: u64,
}

impl FluxTensor {
    /// Builds a detector after validating `config`.
    pub fn new(config: FluxConfig) -> Result<Self> {
        config.validate()?;
        Ok(FluxTensor {
            dx: Kernel::derivative(config.n_ds)?,
            px: Kernel::smoothing(config.n_ds)?,
            dt1: Kernel::derivative(config.n_dt)?,
            dt2: Kernel::second_derivative(config.n_dt)?,
            config,
            buffers: None,
            raw_count: 0,
            energy_count: 0,
            frames_in: 0,
            frames_out: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &FluxConfig {
        &self.config
    }

    /// Frames between an input and its result.
    pub fn latency(&self) -> usize {
        self.config.latency()
    }

    /// Input frames accepted since the stream started.
    pub fn frames_in(&self) -> u64 {
        self.frames_in
    }

    /// `(height, width)` of the current stream, if it has started.
    pub fn frame_size(&self) -> Option<(usize, usize)> {
        self.buffers.as_ref().map(|b| (b.height, b.width))
    }

    /// Forgets the stream (keeps allocated buffers when the next stream has the same size).
    pub fn reset(&mut self) {
        self.raw_count = 0;
        self.energy_count = 0;
        self.frames_in = 0;
        self.frames_out = 0;
    }

    /// Validates `frame` against the stream without changing any state.
    fn check(&self, frame: &FrameView<'_>) -> Result<()> {
        frame.validate()?;
        if self.frames_in > 0 {
            if let Some(b) = &self.buffers {
                let (h, w) = frame.dim();
                if (h, w) != (b.height, b.width) {
                    return Err(Error::ShapeMismatch {
                        expected_height: b.height,
                        expected_width: b.width,
                        got_height: h,
                        got_width: w,
                    });
                }
                if frame.pixel_type() != b.pixel_type {
                    return Err(Error::DtypeMismatch {
                        expected: b.pixel_type,
                        got: frame.pixel_type(),
                    });
                }
            }
        }
        Ok(())
    }

    fn ensure_buffers(&mut self, h: usize, w: usize, pixel_type: PixelType) {
        if let Some(b) = &mut self.buffers {
            if b.height == h && b.width == w {
                b.pixel_type = pixel_type;
                return;
            }
        }
        let n_bands = h.div_ceil(BAND_ROWS);
        let halo = self.px.radius() + self.config.n_as / 2;
        let band_rows = BAND_ROWS + 2 * halo;
        let band = BandScratch {
            d1: vec![0.0; w],
            d2: vec![0.0; w],
            hx: vec![0.0; band_rows * w],
            hs1: vec![0.0; band_rows * w],
            hs2: vec![0.0; band_rows * w],
            energy_h: vec![0.0; band_rows * w],
            row_a: vec![0.0; w],
            row_b: vec![0.0; w],
            row_c: vec![0.0; w],
            col_sum: vec![0.0; w],
        };
        self.buffers = Some(Buffers {
            height: h,
            width: w,
            pixel_type,
            raw: vec![vec![0.0; h * w]; self.config.n_dt],
            energy: vec![vec![0.0; h * w]; self.config.n_at],
            bands: vec![band; n_bands],
            trace: vec![0.0; h * w],
            mask: vec![false; h * w],
            morph: MorphScratch::default(),
        });
    }

    /// Feeds one `H x W` frame. Returns the result for frame `index - latency` once known.
    ///
    /// On error (empty, non-finite, other shape or dtype than the stream's first frame) the
    /// detector is unchanged and stays usable.
    pub fn push(&mut self, frame: FrameView<'_>) -> Result<Option<FluxFrameRef<'_>>> {
        self.check(&frame)?;
        if self.frames_in == 0 {
            let (h, w) = frame.dim();
            self.ensure_buffers(h, w, frame.pixel_type());
            // Start padding: the first frame stands in for the `latency` frames before it.
            for _ in 0..self.latency() {
                self.write_raw(Some(&frame));
                self.advance();
            }
        }
        self.frames_in += 1;
        self.write_raw(Some(&frame));
        Ok(if self.advance() { self.current() } else { None })
    }

    /// Returns the results not yet delivered (end padding by replicating the last frame) and
    /// resets the detector for a new stream.
    pub fn flush(&mut self) -> Vec<FluxFrame> {
        let mut out = Vec::new();
        self.flush_each(|r| out.push(r.to_owned()));
        out
    }

    /// Like [`flush`](FluxTensor::flush) but hands each result to `f` without copying.
    pub fn flush_each(&mut self, mut f: impl FnMut(FluxFrameRef<'_>)) {
        while self.frames_out < self.frames_in {
            self.write_raw(None);
            if self.advance() {
                if let Some(r) = self.current() {
                    f(r);
                }
            }
        }
        self.reset();
    }

    fn current(&self) -> Option<FluxFrameRef<'_>> {
        let b = self.buffers.as_ref()?;
        let trace = ArrayView2::from_shape((b.height, b.width), &b.trace[..]).ok()?;
        let mask = ArrayView2::from_shape((b.height, b.width), &b.mask[..]).ok()?;
        Some(FluxFrameRef {
            index: self.frames_out - 1,
            trace,
            mask,
        })
    }

    /// Writes `frame` (or, with `None`, a copy of the newest raw frame) into the raw FIFO.
    fn write_raw(&mut self, frame: Option<&FrameView<'_>>) {
        let Some(b) = self.buffers.as_mut() else {
            return;
        };
        let n = b.raw.len();
        let slot = self.raw_count % n;
        match frame {
            Some(f) => f.write_f32(&mut b.raw[slot]),
            None => {
                let prev = (self.raw_count + n - 1) % n;
                let (src, dst) = if prev < slot {
                    let (a, c) = b.raw.split_at_mut(slot);
                    (&a[prev], &mut c[0])
                } else {
                    let (a, c) = b.raw.split_at_mut(prev);
                    (&c[0], &mut a[slot])
                };
                dst.copy_from_slice(src);
            }
        }
        self.raw_count += 1;
    }

    /// Runs the filters for the newest raw frame; returns true when a new result is ready in
    /// `trace`/`mask`.
    fn advance(&mut self) -> bool {
        let n_dt = self.config.n_dt;
        let n_at = self.config.n_at;
        if self.raw_count < n_dt {
            return false;
        }
        let energy_ready = self.energy_count + 1 >= n_at;
        let Some(b) = self.buffers.as_mut() else {
            return false;
        };
        let (h, w) = (b.height, b.width);
        // Raw FIFO rows in time order, oldest first.
        let raw_order: Vec<usize> = (0..n_dt).map(|k| (self.raw_count + k) % n_dt).collect();
        let energy_slot = self.energy_count % n_at;
        let raw: Vec<&[f32]> = raw_order.iter().map(|&i| &b.raw[i][..]).collect();
        let mut energy_slots: Vec<&mut Vec<f32>> = b.energy.iter_mut().collect();
        let (before, rest) = energy_slots.split_at_mut(energy_slot);
        let (current, after) = rest.split_at_mut(1);
        let others: Vec<&[f32]> = before.iter().chain(after.iter()).map(|v| &v[..]).collect();
        let current: &mut [f32] = &mut current[0][..];
        let ctx = BandContext {
            h,
            w,
            raw: &raw,
            dt1: &self.dt1.weights,
            dt2: &self.dt2.weights,
            dx: &self.dx.weights,
            px: &self.px.weights,
            box_r: self.config.n_as / 2,
            n_as: self.config.n_as,
            n_at,
            threshold: self.config.threshold,
            others: &others,
            energy_ready,
        };
        let chunk = BAND_ROWS * w;
        current
            .par_chunks_mut(chunk)
            .zip(b.trace.par_chunks_mut(chunk))
            .zip(b.mask.par_chunks_mut(chunk))
            .zip(b.bands.par_iter_mut())
            .enumerate()
            .for_each(|(i, (((energy, trace), mask), scratch))| {
                ctx.band(i * BAND_ROWS, energy, trace, mask, scratch);
            });
        self.energy_count += 1;
        if !energy_ready {
            return false;
        }
        let cfg = &self.config;
        close_square(&mut b.mask, w, h, cfg.closing_radius, &mut b.morph);
        if cfg.fill_holes {
            fill_holes(&mut b.mask, w, h, &mut b.morph);
        }
        remove_small_regions(&mut b.mask, w, h, cfg.min_area, &mut b.morph);
        self.frames_out += 1;
        true
    }

    /// Runs the detector over a whole `T x H x W` video (same results as streaming it).
    /// Returns the traces and masks, `T x H x W`.
    pub fn process_video(&mut self, video: VideoView<'_>) -> Result<(Array3<f32>, Array3<bool>)> {
        let (t, h, w) = video.dim();
        if t == 0 || h == 0 || w == 0 {
            return Err(Error::EmptyFrame {
                height: h,
                width: w,
            });
        }
        self.reset();
        let mut traces = Array3::<f32>::zeros((t, h, w));
        let mut masks = Array3::<bool>::from_elem((t, h, w), false);
        let mut store = |r: FluxFrameRef<'_>| {
            let i = r.index as usize;
            traces.index_axis_mut(ndarray::Axis(0), i).assign(&r.trace);
            masks.index_axis_mut(ndarray::Axis(0), i).assign(&r.mask);
        };
        for i in 0..t {
            match self.push(video.frame(i)) {
                Ok(Some(r)) => store(r),
                Ok(None) => {}
                Err(e) => {
                    self.reset();
                    return Err(e);
                }
            }
        }
        self.flush_each(store);
        Ok((traces, masks))
    }
}

/// A borrowed `T x H x W` video of one of the accepted pixel types.
#[derive(Debug, Clone, Copy)]
pub enum VideoView<'a> {
    /// 8-bit video.
    U8(ArrayView3<'a, u8>),
    /// 16-bit video.
    U16(ArrayView3<'a, u16>),
    /// Float video.
    F32(ArrayView3<'a, f32>),
}

impl<'a> VideoView<'a> {
    /// `(frames, height, width)`.
    pub fn dim(&self) -> (usize, usize, usize) {
        match self {
            VideoView::U8(a) => a.dim(),
            VideoView::U16(a) => a.dim(),
            VideoView::F32(a) => a.dim(),
        }
    }

    /// Frame `i` as a [`FrameView`].
    pub fn frame(&self, i: usize) -> FrameView<'a> {
        use ndarray::Axis;
        match *self {
            VideoView::U8(a) => FrameView::U8(a.index_axis_move(Axis(0), i)),
            VideoView::U16(a) => FrameView::U16(a.index_axis_move(Axis(0), i)),
            VideoView::F32(a) => FrameView::F32(a.index_axis_move(Axis(0), i)),
        }
    }
}

/// Read-only inputs shared by all bands of one frame.
struct BandContext<'a> {
    h: usize,
    w: usize,
    raw: &'a [&'a [f32]],
    dt1: &'a [f32],
    dt2: &'a [f32],
    dx: &'a [f32],
    px: &'a [f32],
    box_r: usize,
    n_as: usize,
    n_at: usize,
    threshold: f32,
    others: &'a [&'a [f32]],
    energy_ready: bool,
}

impl BandContext<'_> {
    /// Computes the averaged energy of rows `y0..y0 + energy.len()/w`, and, when the energy
    /// FIFO is full, their trace and thresholded mask.
    fn band(
        &self,
        y0: usize,
        energy: &mut [f32],
        trace: &mut [f32],
        mask: &mut [bool],
        s: &mut BandScratch,
    ) {
        let (h, w) = (self.h, self.w);
        let rows = energy.len() / w;
        let hs = self.px.len() / 2;
        let r = self.box_r;
        // Energy rows needed for the box, and horizontal-pass rows needed for those.
        let e_lo = y0.saturating_sub(r);
        let e_hi = (y0 + rows + r).min(h); // exclusive
        let h_lo = e_lo.saturating_sub(hs);
        let h_hi = (e_hi + hs).min(h);
        let mut rows_buf: [&[f32]; 8] = [&[]; 8];
        let n_dt = self.raw.len();

        // 1. Temporal derivatives, then the horizontal passes, per row.
        for y in h_lo..h_hi {
            for (k, raw) in self.raw.iter().enumerate() {
                rows_buf[k] = &raw[y * w..(y + 1) * w];
            }
            weighted_sum_rows(&rows_buf[..n_dt], self.dt1, &mut s.d1);
            weighted_sum_rows(&rows_buf[..n_dt], self.dt2, &mut s.d2);
            let o = (y - h_lo) * w;
            correlate_row(&s.d1, self.dx, &mut s.hx[o..o + w]);
            correlate_row(&s.d1, self.px, &mut s.hs1[o..o + w]);
            correlate_row(&s.d2, self.px, &mut s.hs2[o..o + w]);
        }

        // 2. Vertical passes, squares, horizontal box sum, per energy row.
        let at = |buf: &[f32], yy: isize| -> (usize, usize) {
            let yy = yy.clamp(0, h as isize - 1) as usize;
            let o = (yy - h_lo) * w;
            let _ = buf;
            (o, o + w)
        };
        for y in e_lo..e_hi {
            for (k, out) in [(0usize, &mut s.row_a), (1, &mut s.row_b), (2, &mut s.row_c)] {
                let (buf, weights) = match k {
                    0 => (&s.hx, self.px),  // I_xt = p_y (d_x D1)
                    1 => (&s.hs1, self.dx), // I_yt = d_y (p_x D1)
                    _ => (&s.hs2, self.px), // I_tt = p_y (p_x D2)
                };
                for (j, slot) in rows_buf.iter_mut().enumerate().take(weights.len()) {
                    let (a, b) = at(buf, y as isize + j as isize - hs as isize);
                    *slot = &buf[a..b];
                }
                weighted_sum_rows(&rows_buf[..weights.len()], weights, out);
            }
            for ((a, &b), &c) in s.row_a.iter_mut().zip(&s.row_b).zip(&s.row_c) {
                *a = *a * *a + b * b + c * c;
            }
            let o = (y - e_lo) * w;
            box_sum_row(&s.row_a, r, &mut s.energy_h[o..o + w]);
        }

        // 3. Vertical box sum down the band (running), normalised to an average.
        let e_row = |yy: isize| -> usize {
            let yy = yy.clamp(0, h as isize - 1) as usize;
            (yy - e_lo) * w
        };
        let norm = 1.0 / (self.n_as * self.n_as) as f32;
        s.col_sum.fill(0.0);
        for j in -(r as isize)..=r as isize {
            let o = e_row(y0 as isize + j);
            for (c, &v) in s.col_sum.iter_mut().zip(&s.energy_h[o..o + w]) {
                *c += v;
            }
        }
        for i in 0..rows {
            let y = (y0 + i) as isize;
            if i > 0 {
                let add = e_row(y + r as isize);
                let sub = e_row(y - r as isize - 1);
                for ((c, &a), &b) in s
                    .col_sum
                    .iter_mut()
                    .zip(&s.energy_h[add..add + w])
                    .zip(&s.energy_h[sub..sub + w])
                {
                    *c += a - b;
                }
            }
            for (e, &c) in energy[i * w..(i + 1) * w].iter_mut().zip(&s.col_sum) {
                *e = c * norm;
            }
        }

        // 4. Temporal average over the energy FIFO and threshold.
        if self.energy_ready {
            let off = y0 * w;
            let n = energy.len();
            trace.copy_from_slice(energy);
            for other in self.others {
                for (t, &v) in trace.iter_mut().zip(&other[off..off + n]) {
                    *t += v;
                }
            }
            let inv = 1.0 / self.n_at as f32;
            for (m, t) in mask.iter_mut().zip(trace.iter_mut()) {
                *t *= inv;
                *m = *t > self.threshold;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn moving_square(t: usize, h: usize, w: usize) -> Array3<u8> {
        Array3::from_shape_fn((t, h, w), |(f, y, x)| {
            let x0 = 5 + 2 * f;
            if (10..20).contains(&y) && (x0..x0 + 10).contains(&x) {
                200
            } else {
                40
            }
        })
    }

    #[test]
    fn one_result_per_frame_in_order() {
        let video = moving_square(12, 40, 60);
        let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
        assert_eq!(ft.latency(), 5);
        let mut indices = Vec::new();
        for i in 0..12 {
            let r = ft
                .push(FrameView::U8(video.index_axis(ndarray::Axis(0), i)))
                .unwrap();
            if let Some(r) = r {
                indices.push(r.index);
            }
        }
        assert_eq!(indices, (0..7).collect::<Vec<_>>());
        let tail: Vec<u64> = ft.flush().iter().map(|r| r.index).collect();
        assert_eq!(tail, (7..12).collect::<Vec<_>>());
    }

    #[test]
    fn short_stream_still_gets_every_result() {
        let video = moving_square(2, 20, 30);
        let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
        for i in 0..2 {
            assert!(ft
                .push(FrameView::U8(video.index_axis(ndarray::Axis(0), i)))
                .unwrap()
                .is_none());
        }
        let tail: Vec<u64> = ft.flush().iter().map(|r| r.index).collect();
        assert_eq!(tail, vec![0, 1]);
    }

    #[test]
    fn static_scene_has_zero_trace_and_moving_square_is_found() {
        let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
        let still = Array3::from_shape_fn((8, 30, 40), |(_, y, x)| ((x * 7 + y * 3) % 50) as u8);
        let (traces, masks) = ft.process_video(VideoView::U8(still.view())).unwrap();
        assert!(traces.iter().all(|&v| v.abs() < 1e-3));
        assert!(masks.iter().all(|&m| !m));
        let video = moving_square(12, 40, 60);
        let (_, masks) = ft.process_video(VideoView::U8(video.view())).unwrap();
        let m6 = masks.index_axis(ndarray::Axis(0), 6);
        assert!(m6[[15, 17 + 5]]); // inside the square at frame 6 (x0 = 17)
        assert!(!m6[[35, 5]]);
    }

    #[test]
    fn bad_frames_are_rejected_and_detector_stays_usable() {
        let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
        let a = Array2::<u8>::zeros((10, 12));
        ft.push(FrameView::U8(a.view())).unwrap();
        let b = Array2::<u8>::zeros((10, 13));
        assert!(matches!(
            ft.push(FrameView::U8(b.view())),
            Err(Error::ShapeMismatch { .. })
        ));
        let c = Array2::<u16>::zeros((10, 12));
        assert!(matches!(
            ft.push(FrameView::U16(c.view())),
            Err(Error::DtypeMismatch { .. })
        ));
        let mut d = Array2::<f32>::zeros((10, 12));
        d[[3, 4]] = f32::NAN;
        assert!(matches!(
            ft.push(FrameView::F32(d.view())),
            Err(Error::NonFinite { row: 3, col: 4, .. })
        ));
        let e = Array2::<u8>::zeros((0, 12));
        assert!(matches!(
            ft.push(FrameView::U8(e.view())),
            Err(Error::EmptyFrame { .. })
        ));
        assert_eq!(ft.frames_in(), 1);
        ft.push(FrameView::U8(a.view())).unwrap();
        assert_eq!(ft.flush().len(), 2);
    }

    #[test]
    fn config_is_validated() {
        for cfg in [
            FluxConfig {
                n_ds: 4,
                ..Default::default()
            },
            FluxConfig {
                n_dt: 9,
                ..Default::default()
            },
            FluxConfig {
                n_as: 8,
                ..Default::default()
            },
            FluxConfig {
                n_at: 0,
                ..Default::default()
            },
            FluxConfig {
                threshold: f32::NAN,
                ..Default::default()
            },
        ] {
            assert!(matches!(FluxTensor::new(cfg), Err(Error::Config(_))));
        }
    }
}
