//! The flux tensor motion detector (Section II-B/C): streaming `trace(J_F)` and the motion
//! mask `FGM`.
//!
//! # The equations
//!
//! With `I(x, y, t)` the input video, the flux tensor (eq. 11) is the local average, over a
//! `W x W` spatial window and `n_at` frames, of the outer product of the temporal derivative
//! of the spatio-temporal gradient:
//!
//! ```text
//!            | I_xt^2      I_xt I_yt   I_xt I_tt |
//! J_F = avg  | I_xt I_yt   I_yt^2      I_yt I_tt |        (eq. 11)
//!            | I_xt I_tt   I_yt I_tt   I_tt^2    |
//! ```
//!
//! Only its trace is needed: it is large where the image changes in time, and zero on a
//! static scene whatever its texture (eq. 13):
//!
//! ```text
//! trace(J_F) = avg over W x W x n_at of  I_xt^2 + I_yt^2 + I_tt^2        (eq. 13)
//! FGM        = trace(J_F) > T,  then a closing, hole filling and small-blob removal
//! ```
//!
//! The derivatives are separable filters ([`crate::filters`]): `p` smoothing and `d`
//! derivative of `n_ds` taps in space, `d` and `d2` (second derivative) of `n_dt` taps in
//! time:
//!
//! ```text
//! I_xt = d_t  * d_x * p_y * I
//! I_yt = d_t  * p_x * d_y * I
//! I_tt = d2_t * p_x * p_y * I
//! ```
//!
//! and the average is a `W x W` box (`W = n_as`) in space and a mean over `n_at` frames.
//!
//! # How it is computed
//!
//! The separable passes are linear, so their order is free. Unlike the paper's FIFO of
//! spatially filtered frames, we keep a FIFO of the `n_dt` raw frames and apply the temporal
//! derivatives first: one frame gives two temporal derivative images (`D1 = d_t * I`,
//! `D2 = d2_t * I`) instead of three spatial ones, and the spatial passes, the squares and
//! the box average then run band by band on rows that stay in cache. A second FIFO holds the
//! `n_at` spatially averaged energies for the temporal average, kept as a running mean.
//! Both running sums (the vertical box sum and the temporal mean) carry an error bound and
//! are summed afresh when it exceeds a few ulps of the largest value in their current
//! window, so a spike's rounding error does not outlive it (`kernels.rs`). Bands run in column tiles, and both
//! FIFOs (and the running mean) are stored tile by tile, so that each tile reads its rows
//! from memory as one run.
//!
//! Stream semantics (docs/design.md): the result for frame `t` is known once frame
//! `t + latency` has arrived, `latency = (n_dt - 1)/2 + (n_at - 1)/2`; the stream is padded at
//! both ends by replicating the first and last frame, so every input frame gets exactly one
//! result, in order; [`FluxTensor::flush`] returns the tail. Spatially, every 1-D pass
//! replicates the edge of its own input.
//!
//! # Files
//!
//! * `mod.rs` (this file): the algorithm, the configuration and the stream API; safe to edit.
//! * `kernels.rs`: tuned loops that must stay bit-identical (golden tests); the only place
//!   for `multiversion`, intrinsics and hand-blocked loops. See `docs/flux-kernels.md`.
//! * `layout.rs`: the raw FIFO, its tile-by-tile frame layout, band and tile geometry and
//!   the per-band scratch rings.

mod kernels;
mod layout;
#[cfg(test)]
mod tests;
mod threshold;

use ndarray::{Array2, Array3, ArrayView2, Zip};
use rayon::iter::Either;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::aligned::AlignedBuf;
use crate::dispatch;
use crate::error::{Error, Result};
use crate::filters::Kernel;
use crate::frame::{FrameView, OwnedFrame, PixelType};
use crate::morphology::{packed_words, postprocess_packed, unpack, MorphScratch};
use kernels::{run_band, threshold_row, BandContext};
use layout::{band_rows, column_tiles, padded_width, BandScratch, RawLayout, RawRing};
pub(crate) use threshold::ObjectCells;
use threshold::{white_noise_gain, NoiseLevel};

pub use crate::frame::VideoView;
pub use threshold::Threshold;

/// Configuration of [`FluxTensor`]. `Default` holds the paper's filters and windows with
/// the automatic threshold; [`FluxConfig::paper`] the paper's fixed `T = 4`.
///
/// A fixed threshold `T` is in squared input units per pixel per frame: `T = 4` is the
/// paper's value for its 8-bit sensor. For other units it scales with the square of the
/// gain (`4 * 256^2` for the same sensor at 16 bits, `4 / 255^2` for float video in
/// `[0, 1]`); the automatic threshold ([`Threshold::Auto`]) finds it from the noise instead.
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
    /// T: the trace threshold, `"auto"` (from the sensor's noise) or a fixed number (input
    /// units squared; the paper's 4 for 8-bit input).
    pub threshold: Threshold,
    /// With the automatic threshold, `T` is this many times the trace's noise level (its
    /// median over the frame); see [`Threshold::Auto`].
    pub noise_factor: f32,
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
            threshold: Threshold::Auto,
            ..FluxConfig::paper()
        }
    }
}

impl FluxConfig {
    /// The paper's configuration (Section II-C): 5-tap filters, a 9 x 9 x 7 average and
    /// the fixed `T = 4`.
    pub fn paper() -> Self {
        FluxConfig {
            n_ds: 5,
            n_dt: 5,
            n_as: 9,
            n_at: 7,
            threshold: Threshold::Fixed(4.0),
            noise_factor: 5.0,
            closing_radius: 2,
            fill_holes: true,
            min_area: 20,
        }
    }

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
        self.threshold.validate()?;
        if !self.noise_factor.is_finite() || self.noise_factor <= 0.0 {
            return Err(Error::Config(format!(
                "noise_factor must be a finite number > 0, got {}",
                self.noise_factor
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
    /// The threshold `T` the mask was cut at.
    pub threshold: f32,
    /// The sensor's noise as the detector sees it: the standard deviation of white noise
    /// that gives the trace's current null level (input units; see [`Threshold::Auto`]).
    pub noise_sigma: f32,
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
    /// The threshold `T` the mask was cut at.
    pub threshold: f32,
    /// The sensor's noise as the detector sees it (see [`FluxFrame::noise_sigma`]).
    pub noise_sigma: f32,
}

impl FluxFrameRef<'_> {
    /// Copies the result into owned arrays.
    pub fn to_owned(&self) -> FluxFrame {
        FluxFrame {
            index: self.index,
            trace: self.trace.to_owned(),
            mask: self.mask.to_owned(),
            threshold: self.threshold,
            noise_sigma: self.noise_sigma,
        }
    }
}

/// Buffers that depend on the frame size.
#[derive(Debug, Clone)]
struct Buffers {
    height: usize,
    width: usize,
    raw: RawRing,
    raw_layout: RawLayout,
    /// FIFO of the last n_at spatially averaged energies, in band-tile order
    /// (`layout::tile_row_offset`).
    energy: Vec<AlignedBuf<f32>>,
    bands: Vec<BandScratch>,
    /// Rows per band.
    band_rows: usize,
    /// Column tiles of every band (`layout::column_tiles`).
    tiles: Vec<(usize, usize)>,
    /// Running temporal mean of the energy FIFO = trace(J_F) once the FIFO is full, in
    /// band-tile order like the FIFO.
    running: AlignedBuf<f32>,
    /// The result's trace, row-major (what [`FluxTensor::push`] hands out; `push_into`
    /// writes the caller's array instead).
    trace: AlignedBuf<f32>,
    /// The thresholded trace, bit-packed ([`packed_words`] per row), post-processed in place.
    mask_bits: Vec<u64>,
    /// `mask_bits` unpacked: the result's mask.
    mask: AlignedBuf<bool>,
    morph: MorphScratch,
}

impl Buffers {
    /// The motion mask `FGM` from the thresholded trace: closing, hole filling and small-blob
    /// removal on the packed bits, then unpacked into `out` (or the detector's own mask).
    fn finish_mask(&mut self, cfg: &FluxConfig, out: Option<&mut [bool]>, roi: Option<&Roi>) {
        let (h, w) = (self.height, self.width);
        postprocess_packed(
            &mut self.mask_bits,
            w,
            h,
            cfg.closing_radius,
            cfg.fill_holes,
            cfg.min_area,
            &mut self.morph,
        );
        let mask = out.unwrap_or(&mut self.mask[..]);
        unpack(&self.mask_bits, w, h, mask);
        if let Some(watched) = roi.and_then(|r| r.mask.as_slice()) {
            // After the post-processing too: a closing or a filled hole may reach out.
            mask.par_chunks_mut(w.max(1))
                .zip(watched.par_chunks(w.max(1)))
                .for_each(|(m, r)| m.iter_mut().zip(r).for_each(|(m, &r)| *m &= r));
        }
    }
}

/// A region of interest (see [`FluxTensor::set_roi`]): its mask, the frame the pixels
/// outside it are frozen at, and the frame the detector is given.
#[derive(Debug, Clone)]
struct Roi {
    /// `H x W`, standard layout; true where watched.
    mask: Array2<bool>,
    frozen: Option<OwnedFrame>,
    frame: Option<OwnedFrame>,
}

impl Roi {
    /// Writes `frame` into `self.frame` with the pixels outside the region replaced by the
    /// stream's first frame (`first`: this is it).
    fn apply(&mut self, frame: FrameView<'_>, first: bool) {
        if first || self.frozen.is_none() {
            OwnedFrame::store(&mut self.frozen, frame);
        }
        OwnedFrame::store(&mut self.frame, frame);
        let mask = &self.mask;
        if let (Some(f), Some(z)) = (self.frame.as_mut(), self.frozen.as_ref()) {
            dispatch!(zip (f, z), (f, z) => {
                Zip::from(f).and(z).and(mask).par_for_each(|v, &z, &m| {
                    if !m {
                        *v = z;
                    }
                });
            }, else ());
        }
    }
}

/// Streaming flux tensor motion detector (Section II).
///
/// Feed frames with [`push`](FluxTensor::push); each call returns the result for the frame
/// `latency` frames back (or nothing while the pipeline fills). [`flush`](FluxTensor::flush)
/// returns the remaining results and readies the detector for a new stream. Memory is
/// constant: two FIFOs and per-band scratch, allocated once for the frame size.
///
/// ```rust
/// use fluxcore::{FluxConfig, FluxTensor, FrameView};
/// use ndarray::Array2;
///
/// # fn main() -> fluxcore::Result<()> {
/// let mut ft = FluxTensor::new(FluxConfig::default())?;
/// let mut results = Vec::new();
/// for t in 0..20 {
///     // A bright 8 x 8 square moving right by 2 pixels a frame over a grey background.
///     let frame = Array2::from_shape_fn((48, 64), |(y, x)| {
///         if (20..28).contains(&y) && (10 + 2 * t..18 + 2 * t).contains(&x) { 220u8 } else { 40 }
///     });
///     if let Some(r) = ft.push(FrameView::U8(frame.view()))? {
///         results.push(r.to_owned());
///     }
/// }
/// // The last `latency` results come at the end of the stream.
/// results.extend(ft.flush());
/// assert_eq!(results.len(), 20);
/// assert!(results[10].mask.iter().any(|&m| m));
/// assert_eq!(results[10].trace.dim(), (48, 64));
/// # Ok(())
/// # }
/// ```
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
    /// The trace's null level, for the automatic threshold and the noise report.
    noise: NoiseLevel,
    /// Whether the stream's end is being padded (`flush`): the replicated frames have no
    /// noise in time, so the level is kept as it was.
    flushing: bool,
    /// `T` and the noise of the latest result.
    last_threshold: f32,
    last_noise_sigma: f32,
    /// The region of interest, if any.
    roi: Option<Roi>,
    /// Where objects were last seen, when the caller knows: the level then also looks at
    /// the trace away from them ([`NoiseLevel::update_in`]).
    objects: Option<ObjectCells>,
}

impl FluxTensor {
    /// Builds a detector after validating `config`.
    pub fn new(config: FluxConfig) -> Result<Self> {
        config.validate()?;
        let dx = Kernel::derivative(config.n_ds)?;
        let px = Kernel::smoothing(config.n_ds)?;
        let dt1 = Kernel::derivative(config.n_dt)?;
        let dt2 = Kernel::second_derivative(config.n_dt)?;
        let gain = white_noise_gain(&dx.weights, &px.weights, &dt1.weights, &dt2.weights);
        let warmup = 2 * config.latency() as u64 + 1;
        Ok(FluxTensor {
            dx,
            px,
            dt1,
            dt2,
            config,
            buffers: None,
            raw_count: 0,
            energy_count: 0,
            frames_in: 0,
            frames_out: 0,
            noise: NoiseLevel::new(gain, warmup),
            flushing: false,
            last_threshold: 0.0,
            last_noise_sigma: 0.0,
            roi: None,
            objects: None,
        })
    }

    /// Watches only the pixels where `roi` is true (`H x W`, the frames' size; CDnet's
    /// `ROI.bmp` with nonzero = watched), or every pixel with `None`; starts a new stream.
    ///
    /// Outside the region the detector is given the stream's first frame, frozen: the
    /// trace is a local average over a `W x W` window of derivatives in time, so a frame
    /// that does not change outside the region adds nothing to it, and motion outside
    /// cannot reach the pixels inside through the windows (masking the result alone would
    /// let it). The automatic threshold's noise level is the median over the region, and
    /// the mask `FGM` is false outside it (after the post-processing, which may otherwise
    /// reach out). Inside the region, within a window of its border, the trace is that of
    /// a scene still outside.
    ///
    /// ```rust
    /// use fluxcore::{FluxConfig, FluxTensor, FrameView};
    /// use ndarray::Array2;
    ///
    /// let mut ft = FluxTensor::new(FluxConfig::default())?;
    /// // Watch the left half only; a square moves in the right half.
    /// let roi = Array2::from_shape_fn((48, 64), |(_, x)| x < 32);
    /// ft.set_roi(Some(roi.view()))?;
    /// let mut any = false;
    /// for t in 0..20 {
    ///     let frame = Array2::from_shape_fn((48, 64), |(y, x)| {
    ///         if (20..28).contains(&y) && (36 + t..44 + t).contains(&x) { 220u8 } else { 40 }
    ///     });
    ///     if let Some(r) = ft.push(FrameView::U8(frame.view()))? {
    ///         any |= r.mask.iter().any(|&m| m);
    ///     }
    /// }
    /// assert!(!any);
    /// # Ok::<(), fluxcore::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::EmptyRoi`] when `roi` watches no pixel; a mask of another size than the
    /// frames is [`Error::RoiSize`] at the first frame.
    pub fn set_roi(&mut self, roi: Option<ArrayView2<'_, bool>>) -> Result<()> {
        self.roi = match roi {
            Some(m) => {
                if !m.iter().any(|&v| v) {
                    let (height, width) = m.dim();
                    return Err(Error::EmptyRoi { height, width });
                }
                Some(Roi {
                    mask: m.as_standard_layout().into_owned(),
                    frozen: None,
                    frame: None,
                })
            }
            None => None,
        };
        self.reset();
        Ok(())
    }

    /// The cells of where objects were last seen, for `h x w` frames (all false when
    /// newly sized), for the caller to fill before the next [`push`](Self::push); from then
    /// on the automatic threshold also looks at the trace away from them.
    pub(crate) fn object_cells(&mut self, h: usize, w: usize) -> &mut ObjectCells {
        let cells = self.objects.get_or_insert_with(ObjectCells::default);
        if !cells.fits(h, w) {
            cells.reset(h, w);
        }
        cells
    }

    /// The region of interest, if one is set.
    pub fn roi(&self) -> Option<ArrayView2<'_, bool>> {
        self.roi.as_ref().map(|r| r.mask.view())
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

    /// The threshold `T` of the latest result (0 before the first).
    pub fn last_threshold(&self) -> f32 {
        self.last_threshold
    }

    /// The noise estimate of the latest result ([`FluxFrame::noise_sigma`]; 0 before the
    /// first).
    pub fn last_noise_sigma(&self) -> f32 {
        self.last_noise_sigma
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
        self.objects = None;
    }

    /// Validates `frame` against the stream without changing any state.
    fn check(&self, frame: &FrameView<'_>) -> Result<()> {
        frame.validate()?;
        if let Some(r) = &self.roi {
            crate::register::check_roi_size(frame.dim(), r.mask.dim())?;
        }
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
                if frame.pixel_type() != b.raw.pixel_type() {
                    return Err(Error::DtypeMismatch {
                        expected: b.raw.pixel_type(),
                        got: frame.pixel_type(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Makes the buffers fit the new stream's first frame and clears the FIFO state.
    fn start_stream(&mut self, h: usize, w: usize, pixel_type: PixelType) {
        self.noise.start(pixel_type);
        if let Some(b) = &mut self.buffers {
            if b.height == h && b.width == w {
                if b.raw.pixel_type() != pixel_type {
                    b.raw = RawRing::new(pixel_type, self.config.n_dt, b.raw_layout.len());
                }
                b.energy.iter_mut().for_each(|e| e.fill(0.0));
                b.running.fill(0.0);
                return;
            }
        }
        let rows = band_rows(h);
        let n_bands = h.div_ceil(rows);
        let n_ds = self.px.weights.len();
        let tiles = column_tiles(w);
        let r = self.config.n_as / 2;
        let widest = tiles.iter().map(|(a, b)| b - a).max().unwrap_or(w);
        let stride = padded_width((widest + 2 * r).min(w));
        let raw_layout = RawLayout::new(h, w, rows, &tiles, r, n_ds / 2);
        let band = BandScratch::new(stride, widest, n_ds, r);
        self.buffers = Some(Buffers {
            height: h,
            width: w,
            raw: RawRing::new(pixel_type, self.config.n_dt, raw_layout.len()),
            raw_layout,
            energy: (0..self.config.n_at)
                .map(|_| AlignedBuf::new(h * w, 0.0))
                .collect(),
            bands: vec![band; n_bands],
            band_rows: rows,
            tiles,
            running: AlignedBuf::new(h * w, 0.0),
            trace: AlignedBuf::new(h * w, 0.0),
            mask_bits: vec![0; packed_words(w) * h],
            mask: AlignedBuf::new(h * w, false),
            morph: MorphScratch::default(),
        });
    }

    /// Feeds one `H x W` frame. Returns the result for frame `index - latency` once known.
    ///
    /// On error (empty, non-finite, other shape or dtype than the stream's first frame) the
    /// detector is unchanged and stays usable.
    pub fn push(&mut self, frame: FrameView<'_>) -> Result<Option<FluxFrameRef<'_>>> {
        self.check(&frame)?;
        Ok(if self.feed_watched(&frame, None) {
            self.current()
        } else {
            None
        })
    }

    /// Like [`push`](FluxTensor::push), but writes the result into `trace_out` and
    /// `mask_out` (`H * W` values each, row-major) and returns the index of the frame it
    /// describes. The bands write the trace as they compute it and the mask is unpacked
    /// straight into `mask_out`, so there is no copy of the result afterwards (fluxpy hands
    /// these buffers to numpy). While the pipeline fills, nothing is written and the result
    /// is `None`.
    pub fn push_into(
        &mut self,
        frame: FrameView<'_>,
        trace_out: &mut [f32],
        mask_out: &mut [bool],
    ) -> Result<Option<u64>> {
        self.check(&frame)?;
        let (h, w) = frame.dim();
        for (what, got) in [("trace", trace_out.len()), ("mask", mask_out.len())] {
            if got != h * w {
                return Err(Error::OutputSize {
                    what,
                    expected: h * w,
                    got,
                });
            }
        }
        let ready = self.feed_watched(&frame, Some((trace_out, mask_out)));
        Ok(ready.then(|| self.frames_out - 1))
    }

    /// [`feed`](Self::feed) of the frame as the region of interest has it, if one is set.
    fn feed_watched(
        &mut self,
        frame: &FrameView<'_>,
        out: Option<(&mut [f32], &mut [bool])>,
    ) -> bool {
        let first = self.frames_in == 0;
        let Some(roi) = self.roi.as_mut() else {
            return self.feed(frame, out);
        };
        roi.apply(*frame, first);
        // Out of the region while the detector runs (which reads the region's mask).
        let watched = roi.frame.take();
        let ready = match &watched {
            Some(f) => self.feed(&f.view(), out),
            None => self.feed(frame, out),
        };
        if let Some(r) = self.roi.as_mut() {
            r.frame = watched;
        }
        ready
    }

    /// Takes a checked frame into the stream and runs the filters; true when a result is
    /// ready (in the detector's buffers, or in `out`).
    fn feed(&mut self, frame: &FrameView<'_>, out: Option<(&mut [f32], &mut [bool])>) -> bool {
        if self.frames_in == 0 {
            let (h, w) = frame.dim();
            self.start_stream(h, w, frame.pixel_type());
            // Start padding: the first frame stands in for the `latency` frames before it.
            for _ in 0..self.latency() {
                self.write_raw(Some(frame));
                self.advance(None, None);
            }
        }
        self.frames_in += 1;
        // Once the raw FIFO is full, the bands copy the frame into it as they go.
        let fused = self.raw_count + 1 >= self.config.n_dt && frame.is_contiguous();
        if !fused {
            self.write_raw(Some(frame));
        }
        self.advance(fused.then_some(frame), out)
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
        self.flushing = true;
        while self.frames_out < self.frames_in {
            self.write_raw(None);
            if self.advance(None, None) {
                if let Some(r) = self.current() {
                    f(r);
                }
            }
        }
        self.flushing = false;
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
            threshold: self.last_threshold,
            noise_sigma: self.last_noise_sigma,
        })
    }

    /// Writes `frame` (or, with `None`, a copy of the newest raw frame) into the raw FIFO.
    fn write_raw(&mut self, frame: Option<&FrameView<'_>>) {
        let Some(b) = self.buffers.as_mut() else {
            return;
        };
        let n = self.config.n_dt;
        let slot = self.raw_count % n;
        match frame {
            Some(f) => {
                b.raw.write(slot, f, &b.raw_layout);
            }
            None => b.raw.replicate((self.raw_count + n - 1) % n, slot),
        }
        self.raw_count += 1;
    }

    /// Runs the filters for the newest raw frame; returns true when a new result is ready in
    /// `trace`/`mask`, or with `out`, in `out`'s trace and mask (the detector's own `mask`
    /// is then left as it was). With `new`, a contiguous frame of the stream's type, the
    /// newest frame is `new` itself, not yet in the raw FIFO (which must be full): the bands
    /// read it from there and copy it into the FIFO.
    fn advance(
        &mut self,
        new: Option<&FrameView<'_>>,
        out: Option<(&mut [f32], &mut [bool])>,
    ) -> bool {
        let n_dt = self.config.n_dt;
        let n_at = self.config.n_at;
        if new.is_some() {
            self.raw_count += 1;
        }
        if self.raw_count < n_dt {
            return false;
        }
        let Some(b) = self.buffers.as_mut() else {
            return false;
        };
        let first = self.raw_count % n_dt;
        let es = b.raw.pixel_type().bytes();
        // `feed` passes `new` only when it fits the FIFO (the stream's type, contiguous);
        // checked here as well, so that `ordered_with_new` cannot fail below (a fallback
        // to `ordered` in its `None` arm would not pass the borrow checker).
        let fits = new.filter(|f| f.pixel_type() == b.raw.pixel_type() && f.is_contiguous());
        let (raw, copy) = match fits {
            Some(f) => match b.raw.ordered_with_new(first, f) {
                Some((raw, slot)) => (raw, Some(slot)),
                None => return false,
            },
            None => (b.raw.ordered(first), None),
        };
        let (h, w) = (b.height, b.width);
        let energy_slot = self.energy_count % n_at;
        let (before, rest) = b.energy.split_at_mut(energy_slot);
        let (current, after) = rest.split_at_mut(1);
        let produce = self.energy_count + 1 >= n_at;
        // The automatic threshold of a result is the level of the results before it; the
        // first result of a stream has none yet and is cut once its own trace is known.
        let threshold = match self.config.threshold {
            Threshold::Fixed(t) => t,
            Threshold::Auto => self
                .noise
                .level()
                .map_or(f32::INFINITY, |l| self.config.noise_factor * l),
        };
        let ctx = BandContext {
            h,
            w,
            tiles: &b.tiles,
            raw,
            raw_layout: &b.raw_layout,
            band_rows: b.band_rows,
            n_dt,
            dt1: &self.dt1.weights,
            dt2: &self.dt2.weights,
            dx: &self.dx.weights,
            px: &self.px.weights,
            n_as: self.config.n_as,
            inv_box_area: 1.0 / (self.config.n_as * self.config.n_as) as f32,
            inv_n_at: 1.0 / n_at as f32,
            threshold,
            n_at,
            slot: energy_slot,
            // For the tile rows whose running mean is summed exactly (kernels.rs decides).
            others: (&*before, &*after),
            first: self.energy_count == 0,
        };
        let chunk = b.band_rows * w;
        let rows = b.band_rows;
        let words = packed_words(w);
        let (mut out_trace, mask_out) = match out {
            Some((t, m)) => (Some(t), Some(m)),
            None => (None, None),
        };
        // While the energy FIFO fills there is no result to write out; then the result goes
        // to `out`, or to the detector's own trace and mask.
        let n_bands = b.bands.len();
        let trace_out = match out_trace.as_deref_mut() {
            _ if !produce => Either::Right((0..n_bands).into_par_iter().map(|_| None)),
            Some(t) => Either::Left(t.par_chunks_mut(chunk).map(Some)),
            None => Either::Left(b.trace.par_chunks_mut(chunk).map(Some)),
        };
        // Band i copies its blocks of the new frame into its part of the raw FIFO's slot.
        let copy_to = match copy {
            Some(slot) => Either::Left(slot.par_chunks_mut(b.raw_layout.part * es).map(Some)),
            None => Either::Right((0..n_bands).into_par_iter().map(|_| None)),
        };
        current[0]
            .par_chunks_mut(chunk)
            .zip(b.running.par_chunks_mut(chunk))
            .zip(b.mask_bits.par_chunks_mut(rows * words))
            .zip(b.bands.par_iter_mut())
            .zip(trace_out)
            .zip(copy_to)
            .enumerate()
            .for_each(
                |(i, (((((energy, trace), mask_bits), scratch), trace_out), copy_to))| {
                    run_band(
                        &ctx,
                        i * rows,
                        energy,
                        (trace, trace_out),
                        mask_bits,
                        scratch,
                        copy_to,
                    );
                },
            );
        self.energy_count += 1;
        if !produce {
            return false;
        }
        let trace: &[f32] = out_trace.as_deref().unwrap_or(&b.trace[..]);
        let level = match self.noise.level() {
            Some(l) if self.flushing => l,
            _ => {
                let roi = self.roi.as_ref().and_then(|r| r.mask.as_slice());
                self.noise
                    .update_in(trace, h, w, roi, self.objects.as_ref())
            }
        };
        self.last_threshold = if threshold.is_finite() {
            threshold
        } else {
            let t = self.config.noise_factor * level;
            b.mask_bits
                .par_chunks_mut(words)
                .zip(trace.par_chunks(w))
                .for_each(|(bits, row)| threshold_row(row, t, bits));
            t
        };
        self.last_noise_sigma = self.noise.sigma().unwrap_or(0.0);
        b.finish_mask(&self.config, mask_out, self.roi.as_ref());
        self.frames_out += 1;
        true
    }

    /// Runs the detector over a whole `T x H x W` video (same results as streaming it).
    /// Returns the traces and masks, `T x H x W`.
    pub fn process_video(&mut self, video: VideoView<'_>) -> Result<(Array3<f32>, Array3<bool>)> {
        let (t, h, w) = video.dim();
        if t == 0 {
            return Err(Error::EmptyVideo {
                frames: t,
                height: h,
                width: w,
            });
        }
        if h == 0 || w == 0 {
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
