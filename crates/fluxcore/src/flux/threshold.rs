//! The threshold `T` of the motion mask: fixed (the paper's `T = 4`) or estimated from the
//! sensor's noise, frame by frame.
//!
//! # The automatic threshold
//!
//! On a static scene with white noise of standard deviation `sigma`, every derivative in
//! eq. 13 is a linear filter of the noise, so `E[trace(J_F)] = K sigma^2` with
//!
//! ```text
//! K = |d_t|^2 (|d_x|^2 |p_y|^2 + |p_x|^2 |d_y|^2) + |d2_t|^2 |p_x|^2 |p_y|^2
//! ```
//!
//! (`|k|^2` the sum of a kernel's squared taps; the averages do not change the mean). The
//! trace averages `W^2 n_at` correlated squares, so its null distribution is narrow: on white
//! Gaussian noise with the default windows its median is 0.98 of its mean and the largest of
//! 3 million values 3.3 times the mean. Most pixels of a surveillance frame are not moving,
//! so the median of the trace over the frame is the null level `L` whatever the noise's
//! spectrum, the camera's gain, the units or the fixed-pattern noise (which does not change
//! in time); `T = noise_factor * L` then sits above the whole null distribution. With the
//! default `noise_factor = 5` and a sensor of noise 3.5 grey levels this is `T = 3.9`,
//! the paper's `T = 4`.
//!
//! The level follows the camera slowly: it drops at once to a lower frame median (the true
//! noise is the lowest level seen; a frame full of motion or a gain jump only raises it),
//! and rises by at most a factor `2^(1/RISE_HALVING_FRAMES)` per frame. While the first
//! results of a stream are computed on start padding (replicated first frame, which has no
//! noise in time) it follows the frame median directly. Where the caller says where the
//! objects are (below), what the trace away from them asks for is followed up by a factor
//! 2 every `OBJECT_FREE_RISE_HALVING_FRAMES` frames: motion the caller knows of cannot
//! raise it (what it does not know of can: the visible detector's caller leaves moving
//! shadows out of its objects, and an object just entering is in no cell), and a video
//! recorder's keyframe, which changes the coding noise of the whole frame at once and
//! leaves the P-frames after it several times noisier, is followed within a few frames
//! instead of tens.
//!
//! Compressed video breaks the narrow null: the codec freezes flat areas and flickers on
//! edges, so the median sits far below the null's tail and static edges pass `T`. A caller
//! that knows where objects were last seen (the fused motion of [`crate::motion`] does, for
//! its visible detector) has the level taken also from the upper quartile of the trace away
//! from them, over 1.5: on white noise that quartile is 1.09 times the median and changes
//! nothing.
//!
//! At a recorder's compression (H.264 crf 23 and above) the codec also removes the sensor's
//! noise: it freezes most of the frame, whose windows' trace sits at the quantisation
//! floor, and refreshes blocks of it now and then. The median and the quartile then fall
//! tenfold and the refreshes pass `T`. Where a fifth of the samples away from the objects
//! are frozen, which a live sensor's noise never leaves, and the caller asks for it (the
//! [`crate::Pipeline`] does for the IR detector, which no shadow moves for, with the
//! objects of its last fused or IR mask), the level is also at least their 99.9th
//! percentile over 3: the refreshes are the codec's noise.
//!
//! A stream without noise (synthetic, or a dead sensor) has a median trace of 0 or of the
//! filters' rounding residue; the level is then at least the trace of one quantisation step
//! (`K / 12`) for integer input, so integer changes of one level still count as motion.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::auto_value::{self, AutoOrNumber};
use crate::error::{Error, Result};
use crate::frame::PixelType;

/// How the motion mask's threshold `T` on `trace(J_F)` is chosen.
///
/// In a config it is the string `"auto"` or a number (TOML `threshold = "auto"`,
/// `threshold = 4.0`; Python `threshold="auto"`, `threshold=4.0`).
///
/// ```rust
/// use fluxcore::flux::Threshold;
///
/// assert_eq!("auto".parse::<Threshold>()?, Threshold::Auto);
/// assert_eq!("4".parse::<Threshold>()?, Threshold::Fixed(4.0));
/// assert_eq!(Threshold::Fixed(4.0).to_string(), "4");
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Threshold {
    /// Estimated from the sensor's noise (the module docs): `T = noise_factor * L`, with
    /// `L` the null level of the trace.
    #[default]
    Auto,
    /// A fixed `T`, in squared input units per pixel per frame (the paper's 4 for its 8-bit
    /// sensor).
    Fixed(f32),
}

impl Threshold {
    /// Checks a fixed value (finite, >= 0).
    ///
    /// # Errors
    /// [`Error::Config`] naming `threshold`.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Threshold::Fixed(t) if !t.is_finite() || t < 0.0 => Err(Error::Config(format!(
                "threshold must be \"auto\" or a finite number >= 0, got {t}"
            ))),
            _ => Ok(()),
        }
    }
}

impl fmt::Display for Threshold {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Threshold::Auto => f.write_str("auto"),
            Threshold::Fixed(t) => write!(f, "{t}"),
        }
    }
}

impl std::str::FromStr for Threshold {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Threshold::Auto);
        }
        let t: f32 = s.parse().map_err(|_| {
            Error::Config(format!("threshold must be \"auto\" or a number, got {s:?}"))
        })?;
        let t = Threshold::Fixed(t);
        t.validate()?;
        Ok(t)
    }
}

impl Serialize for Threshold {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match *self {
            Threshold::Auto => s.serialize_str("auto"),
            Threshold::Fixed(t) => s.serialize_f64(f64::from(t)),
        }
    }
}

impl<'de> Deserialize<'de> for Threshold {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        auto_value::deserialize(d)
    }
}

impl AutoOrNumber for Threshold {
    const EXPECTING: &'static str = "\"auto\" or a number >= 0";

    fn fixed(v: f64) -> Result<Self> {
        let t = Threshold::Fixed(v as f32);
        t.validate()?;
        Ok(t)
    }
}

/// The level may rise by at most a factor 2 in this many frames.
const RISE_HALVING_FRAMES: f32 = 16.0;

/// ... and by a factor 2 in this many frames where the trace away from the objects asks for
/// it (no object the caller knows of moves there).
const OBJECT_FREE_RISE_HALVING_FRAMES: f32 = 2.0;

/// Where objects are known, the level is at least the upper quartile of the trace away
/// from them over this. On white noise that quartile is 1.09 times the median, so the
/// median decides; on H.264 video (crf 18) the whole frame's is 2-8 times it.
const OBJECT_FREE_QUARTILE_RATIO: f32 = 1.5;

/// ... and at least their 99.9th percentile over this where a codec froze the frame
/// ([`FROZEN_FRACTION`]): on white noise it is about 2 times the median; where a codec
/// freezes flat areas and refreshes blocks of them now and then (H.264 at crf 23 and
/// above) tens of times.
const OBJECT_FREE_TAIL_RATIO: f32 = 3.0;

/// ... where at least this fraction of them is at the quantisation floor: a sensor's noise
/// never leaves a whole window still, a codec that skips blocks does (a third of the frame
/// at crf 23, nine tenths at crf 28); elsewhere the tail is that of fast objects' trace
/// beyond their cells.
const FROZEN_FRACTION: f32 = 0.2;

/// About this many trace values are sampled per frame for the median.
const SAMPLES: usize = 4096;

/// The null level `L` of the trace, followed frame by frame (the module docs).
#[derive(Debug, Clone)]
pub(super) struct NoiseLevel {
    /// `E[trace] / sigma^2` for white noise.
    gain: f32,
    /// Lowest level: the trace of one quantisation step for integer input.
    floor: f32,
    /// Results of this stream that were computed (in part) on start padding.
    warmup: u64,
    results: u64,
    level: Option<f32>,
    samples: Vec<f32>,
}

impl NoiseLevel {
    /// `gain` is `K` above; `warmup` the results whose windows reach the start padding.
    pub(super) fn new(gain: f32, warmup: u64) -> Self {
        NoiseLevel {
            gain,
            floor: 0.0,
            warmup,
            results: 0,
            level: None,
            samples: Vec::with_capacity(SAMPLES * 2),
        }
    }

    /// Forgets the stream; `pixel_type` is the new stream's.
    pub(super) fn start(&mut self, pixel_type: PixelType) {
        self.floor = match pixel_type {
            PixelType::F32 => 0.0,
            _ => self.gain / 12.0,
        };
        self.results = 0;
        self.level = None;
    }

    /// The current level, once a result has been seen.
    pub(super) fn level(&self) -> Option<f32> {
        self.level
    }

    /// The white-noise standard deviation that would give the current level.
    pub(super) fn sigma(&self) -> Option<f32> {
        self.level.map(|l| (l / self.gain).sqrt())
    }

    /// Takes the trace of the next result (`h x w`, row-major) into the level.
    #[cfg(test)]
    pub(super) fn update(&mut self, trace: &[f32], h: usize, w: usize) -> f32 {
        self.update_in(trace, h, w, None, None)
    }

    /// [`update`](Self::update) with the median taken over the pixels of `roi` only (`h x
    /// w`, row-major): outside a region of interest the detector sees a frozen frame,
    /// whose trace is no sample of the sensor's noise.
    ///
    /// With `objects` (where objects were last seen), the frame's level is also at least
    /// the upper quartile of the trace away from them over [`OBJECT_FREE_QUARTILE_RATIO`]:
    /// noise that is not white (a video codec's flicker on edges) has a wide null
    /// distribution, whose median says too little of its tail. Where `objects` asks for it
    /// ([`ObjectCells::tail`]) and a codec froze part of the frame ([`FROZEN_FRACTION`]),
    /// the level is also at least their 99.9th percentile over
    /// [`OBJECT_FREE_TAIL_RATIO`]: the codec's refreshes of frozen blocks are its noise.
    pub(super) fn update_in(
        &mut self,
        trace: &[f32],
        h: usize,
        w: usize,
        roi: Option<&[bool]>,
        objects: Option<&ObjectCells>,
    ) -> f32 {
        let median = self.sample_median(trace, h, w, roi).max(self.floor);
        let mut object_free = 0.0f32;
        if let Some(objects) = objects.filter(|o| o.fits(h, w)) {
            let quartile = self.object_free_quartile(trace, h, w, roi, objects);
            object_free = quartile / OBJECT_FREE_QUARTILE_RATIO;
            if objects.tail && self.frozen_fraction() >= FROZEN_FRACTION {
                let tail = self.sampled_quantile(999, 1000) / OBJECT_FREE_TAIL_RATIO;
                object_free = object_free.max(tail);
            }
        }
        let level = self.follow(median, object_free);
        self.results += 1;
        self.level = Some(level);
        level
    }

    /// The next level after the current one for this frame's estimates, `median` over the whole
    /// frame and `object_free` away from the objects (the module docs): down at once, up by
    /// a bounded step, directly during the warm-up.
    fn follow(&self, median: f32, object_free: f32) -> f32 {
        let now = median.max(object_free);
        match self.level {
            // A level of 0 (a float stream that was still) has no step to rise by.
            Some(l) if self.results >= self.warmup && l > 0.0 => {
                if now <= l {
                    now
                } else {
                    let slow = l * 2f32.powf(1.0 / RISE_HALVING_FRAMES);
                    let fast = l * 2f32.powf(1.0 / OBJECT_FREE_RISE_HALVING_FRAMES);
                    slow.max(object_free.min(fast)).min(now)
                }
            }
            _ => now,
        }
    }

    /// The fraction of the samples at the quantisation floor (or 0): windows a codec froze.
    fn frozen_fraction(&self) -> f32 {
        let frozen = self.samples.iter().filter(|&&v| v <= self.floor).count();
        frozen as f32 / self.samples.len().max(1) as f32
    }

    /// The upper quartile of the trace on the grid of [`sample_median`](Self::sample_median),
    /// over the watched pixels whose cell holds no object (0 when there are none).
    fn object_free_quartile(
        &mut self,
        trace: &[f32],
        h: usize,
        w: usize,
        roi: Option<&[bool]>,
        objects: &ObjectCells,
    ) -> f32 {
        self.sample_grid(trace, h, w, roi, Some(objects));
        self.sampled_quantile(3, 4)
    }

    /// The median of the trace on a regular grid of about [`SAMPLES`] pixels (the trace is
    /// a `W x W` average, so neighbours carry little new information).
    fn sample_median(&mut self, trace: &[f32], h: usize, w: usize, roi: Option<&[bool]>) -> f32 {
        self.sample_grid(trace, h, w, roi, None);
        if let (true, Some(r)) = (self.samples.is_empty(), roi) {
            // A region too small for the grid: all of its pixels.
            self.samples
                .extend(trace.iter().zip(r).filter(|(_, &m)| m).map(|(&v, _)| v));
        }
        self.sampled_quantile(1, 2)
    }

    /// Takes the trace on the grid of [`grid_stride`] into `samples`: the watched pixels,
    /// and with `objects` only those whose cell holds none.
    fn sample_grid(
        &mut self,
        trace: &[f32],
        h: usize,
        w: usize,
        roi: Option<&[bool]>,
        objects: Option<&ObjectCells>,
    ) {
        let stride = grid_stride(h, w);
        self.samples.clear();
        for (cy, y) in (stride / 2..h).step_by(stride).enumerate() {
            let Some(row) = trace.get(y * w..(y + 1) * w) else {
                continue;
            };
            let watched = roi.and_then(|r| r.get(y * w..(y + 1) * w));
            let cells = objects.and_then(|o| o.flags.get(cy * o.cols..(cy + 1) * o.cols));
            for (cx, x) in (stride / 2..w).step_by(stride).enumerate() {
                let free = cells.is_none_or(|c| c.get(cx) == Some(&false));
                if free && watched.is_none_or(|r| r.get(x) == Some(&true)) {
                    self.samples.push(row[x]);
                }
            }
        }
    }

    /// The sample at `num / den` of the sorted samples (0 when there are none).
    fn sampled_quantile(&mut self, num: usize, den: usize) -> f32 {
        if self.samples.is_empty() {
            return 0.0;
        }
        let k = self.samples.len() * num / den;
        let (_, q, _) = self.samples.select_nth_unstable_by(k, f32::total_cmp);
        // Non-finite traces cannot occur (inputs are bounded); guard the level anyway.
        if q.is_finite() {
            q.max(0.0)
        } else {
            0.0
        }
    }
}

/// Where objects are, on the cells of the level's sampling grid: cell `(cy, cx)` covers the
/// pixels `stride` apart from `(cy, cx) * stride`, and holds the sample at their centre.
#[derive(Debug, Clone, Default)]
pub(crate) struct ObjectCells {
    /// The frames' size the cells are for.
    frame: (usize, usize),
    /// The grid's step, pixels ([`grid_stride`] of the frame).
    pub(crate) stride: usize,
    pub(crate) rows: usize,
    pub(crate) cols: usize,
    /// `rows x cols`, row-major: true where an object is, or near.
    pub(crate) flags: Vec<bool>,
    /// Whether the level also follows the tail of the trace away from the objects where a
    /// codec froze the frame ([`OBJECT_FREE_TAIL_RATIO`]): for a detector that nothing but
    /// objects moves for, as IR, where no shadow or cloud does.
    pub(crate) tail: bool,
}

impl ObjectCells {
    /// Sized for `h x w` frames, every flag false.
    pub(crate) fn reset(&mut self, h: usize, w: usize) {
        self.frame = (h, w);
        self.stride = grid_stride(h, w);
        self.rows = h.div_ceil(self.stride);
        self.cols = w.div_ceil(self.stride);
        self.flags.clear();
        self.flags.resize(self.rows * self.cols, false);
    }

    /// Whether the cells are those of `h x w` frames.
    pub(crate) fn fits(&self, h: usize, w: usize) -> bool {
        self.frame == (h, w) && !self.flags.is_empty()
    }
}

/// The step of the sampling grid of an `h x w` trace: about [`SAMPLES`] pixels.
fn grid_stride(h: usize, w: usize) -> usize {
    ((h * w) as f64 / SAMPLES as f64).sqrt().floor().max(1.0) as usize
}

/// `K = E[trace] / sigma^2` for white noise through the kernels of eq. 13.
pub(super) fn white_noise_gain(dx: &[f32], px: &[f32], dt1: &[f32], dt2: &[f32]) -> f32 {
    let sq = |k: &[f32]| k.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>();
    let (dx, px, dt1, dt2) = (sq(dx), sq(px), sq(dt1), sq(dt2));
    (dt1 * 2.0 * dx * px + dt2 * px * px) as f32
}

#[cfg(test)]
mod tests {
    use super::super::{FluxConfig, FluxTensor};
    use super::*;
    use crate::frame::FrameView;
    use crate::test_noise::Gauss;
    use ndarray::{Array2, Array3, Axis};

    /// `t` frames of a grey background with white noise of `sigma` levels and a 12 x 12
    /// square 60 levels warmer moving right by 2 pixels a frame.
    fn noisy_square(t: usize, h: usize, w: usize, sigma: f64, seed: u64) -> Array3<f32> {
        let mut g = Gauss(seed);
        Array3::from_shape_fn((t, h, w), |(f, y, x)| {
            let x0 = 4 + 2 * f;
            let inside = (20..32).contains(&y) && (x0..x0 + 12).contains(&x);
            (100.0 + if inside { 60.0 } else { 0.0 } + sigma * g.next()) as f32
        })
    }

    /// Runs a default detector over `video` (converted by `convert`), returning
    /// `(threshold, noise_sigma, mask)` per frame.
    fn run(
        video: &Array3<f32>,
        cfg: &FluxConfig,
        frame: impl Fn(ndarray::ArrayView2<'_, f32>) -> Frame,
    ) -> Result<Vec<(f32, f32, Array2<bool>)>> {
        let mut ft = FluxTensor::new(cfg.clone())?;
        let mut out = Vec::new();
        for f in video.axis_iter(Axis(0)) {
            let owned = frame(f);
            if let Some(r) = ft.push(owned.view())? {
                out.push((r.threshold, r.noise_sigma, r.mask.to_owned()));
            }
        }
        out.extend(
            ft.flush()
                .into_iter()
                .map(|r| (r.threshold, r.noise_sigma, r.mask)),
        );
        Ok(out)
    }

    enum Frame {
        U8(Array2<u8>),
        U16(Array2<u16>),
        F32(Array2<f32>),
    }

    impl Frame {
        fn view(&self) -> FrameView<'_> {
            match self {
                Frame::U8(a) => FrameView::U8(a.view()),
                Frame::U16(a) => FrameView::U16(a.view()),
                Frame::F32(a) => FrameView::F32(a.view()),
            }
        }
    }

    #[test]
    fn noise_is_estimated_for_every_pixel_type_and_scale(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let video = noisy_square(40, 72, 96, 6.0, 7);
        let cfg = FluxConfig::default();
        let u8s = run(&video, &cfg, |f| {
            Frame::U8(f.mapv(|v| v.round().clamp(0.0, 255.0) as u8))
        })?;
        // counts = a + b * level, a 16-bit copy.
        let u16s = run(&video, &cfg, |f| {
            Frame::U16(f.mapv(|v| (1000.0 + 200.0 * v.round().clamp(0.0, 255.0)) as u16))
        })?;
        let floats = run(&video, &cfg, |f| Frame::F32(f.mapv(|v| v / 255.0)))?;
        for (name, results, unit) in [
            ("u8", &u8s, 1.0),
            ("u16", &u16s, 200.0),
            ("f32", &floats, 1.0 / 255.0),
        ] {
            for (t, (threshold, sigma, mask)) in results.iter().enumerate().skip(12) {
                let s = sigma / unit;
                assert!((5.4..6.6).contains(&s), "{name} frame {t}: sigma {s}");
                assert!(threshold.is_finite() && *threshold > 0.0, "{name} {t}");
                // The square is found and the noise is not.
                let n = mask.iter().filter(|&&m| m).count();
                assert!((100..700).contains(&n), "{name} frame {t}: {n} mask pixels");
            }
        }
        // The 16-bit copy cuts at the same place: masks agree but for ties.
        let differ: usize = u8s
            .iter()
            .zip(&u16s)
            .map(|(a, b)| a.2.iter().zip(b.2.iter()).filter(|(x, y)| x != y).count())
            .sum();
        assert!(differ <= 40 * 72 * 96 / 1000, "{differ} pixels differ");
        Ok(())
    }

    #[test]
    fn a_fixed_threshold_is_used_as_given() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let video = noisy_square(20, 40, 60, 2.0, 3);
        let cfg = FluxConfig::paper();
        for (threshold, sigma, _) in run(&video, &cfg, |f| Frame::F32(f.to_owned()))? {
            assert_eq!(threshold, 4.0);
            assert!(sigma > 1.0 && sigma < 3.0, "{sigma}");
        }
        Ok(())
    }

    #[test]
    fn bad_streams_give_a_finite_threshold_soon(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let cfg = FluxConfig::default();
        // A dead sensor: constant frames.
        let dead = Array3::<f32>::from_elem((20, 40, 60), 77.0);
        for (threshold, sigma, mask) in run(&dead, &cfg, |f| Frame::U8(f.mapv(|v| v as u8)))? {
            assert!(threshold.is_finite() && sigma.is_finite());
            assert!(!mask.iter().any(|&m| m));
        }
        for (threshold, _, mask) in run(&dead, &cfg, |f| Frame::F32(f.to_owned()))? {
            assert!(threshold.is_finite());
            assert!(!mask.iter().any(|&m| m));
        }
        // A stream that starts with a frame of zeros, and one with a hot pixel throughout.
        let mut video = noisy_square(60, 72, 96, 4.0, 11);
        video.index_axis_mut(Axis(0), 0).fill(0.0);
        video.slice_mut(ndarray::s![.., 5, 5]).fill(255.0);
        let results = run(&video, &cfg, |f| Frame::F32(f.to_owned()))?;
        let steady = run(&noisy_square(60, 72, 96, 4.0, 11), &cfg, |f| {
            Frame::F32(f.to_owned())
        })?;
        for t in 20..60 {
            let (a, b) = (results[t].0, steady[t].0);
            assert!((a / b - 1.0).abs() < 0.1, "frame {t}: T {a} vs {b}");
        }
        Ok(())
    }

    #[test]
    fn the_threshold_follows_a_gain_change() -> std::result::Result<(), Box<dyn std::error::Error>>
    {
        // The noise doubles at frame 40: T rises to about 4x within 2 * 16 frames.
        let mut video = noisy_square(120, 72, 96, 3.0, 5);
        let louder = noisy_square(120, 72, 96, 6.0, 6);
        video
            .slice_mut(ndarray::s![40.., .., ..])
            .assign(&louder.slice(ndarray::s![40.., .., ..]));
        let r = run(&video, &FluxConfig::default(), |f| Frame::F32(f.to_owned()))?;
        let before = r[30].0;
        let after = r[110].0;
        assert!((after / before - 4.0).abs() < 0.6, "{before} -> {after}");
        assert!(
            r[41].0 < 1.5 * before,
            "no jump: {} after {before}",
            r[41].0
        );
        Ok(())
    }

    #[test]
    fn threshold_parses_and_round_trips() {
        assert_eq!("AUTO".parse::<Threshold>().ok(), Some(Threshold::Auto));
        assert!("-1".parse::<Threshold>().is_err());
        assert!("nan".parse::<Threshold>().is_err());
        assert!("fast".parse::<Threshold>().is_err());
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct C {
            threshold: Threshold,
        }
        for t in [
            Threshold::Auto,
            Threshold::Fixed(4.0),
            Threshold::Fixed(0.25),
        ] {
            let text = toml::to_string(&C { threshold: t }).unwrap_or_default();
            let back: C = toml::from_str(&text).unwrap_or(C {
                threshold: Threshold::Fixed(-1.0),
            });
            assert_eq!(back.threshold, t, "{text}");
        }
        let int: std::result::Result<C, _> = toml::from_str("threshold = 4");
        assert_eq!(int.ok().map(|c| c.threshold), Some(Threshold::Fixed(4.0)));
        let bad: std::result::Result<C, _> = toml::from_str("threshold = -3.0");
        assert!(bad.is_err());
    }

    #[test]
    fn level_drops_at_once_and_rises_slowly() {
        let mut n = NoiseLevel::new(1.0, 2);
        n.start(PixelType::F32);
        let flat = |v: f32| vec![v; 64 * 64];
        assert_eq!(n.update(&flat(100.0), 64, 64), 100.0);
        // Warm-up: follows the median.
        assert_eq!(n.update(&flat(1.0), 64, 64), 1.0);
        assert_eq!(n.update(&flat(0.5), 64, 64), 0.5);
        // A frame full of motion raises the level by a small step only.
        let up = n.update(&flat(1000.0), 64, 64);
        assert!(up > 0.5 && up < 0.53, "{up}");
        assert_eq!(n.update(&flat(0.4), 64, 64), 0.4);
    }

    #[test]
    fn the_level_follows_the_trace_away_from_the_objects_up_within_a_few_frames() {
        // Objects in the left three quarters of the frame: their cells are marked.
        let mut cells = ObjectCells::default();
        cells.reset(64, 64);
        for (i, f) in cells.flags.iter_mut().enumerate() {
            *f = (i % cells.cols) * cells.stride < 48;
        }
        let frame = |v: f32| vec![v; 64 * 64];
        let mut n = NoiseLevel::new(1.0, 0);
        n.start(PixelType::F32);
        assert_eq!(n.update_in(&frame(1.0), 64, 64, None, Some(&cells)), 1.0);
        // The noise away from the objects rises tenfold (a keyframe of a video, a gain
        // change): the level doubles every OBJECT_FREE_RISE_HALVING_FRAMES frames.
        let louder = frame(10.0);
        let levels: Vec<f32> = (0..8)
            .map(|_| n.update_in(&louder, 64, 64, None, Some(&cells)))
            .collect();
        let step = 2f32.powf(1.0 / OBJECT_FREE_RISE_HALVING_FRAMES);
        assert!((levels[0] - step).abs() < 1e-4, "{levels:?}");
        assert_eq!(levels[5], 10.0 / OBJECT_FREE_QUARTILE_RATIO, "{levels:?}");
        // Beyond what the trace away from the objects asks for, towards the median, the
        // slow step again.
        let slow = 2f32.powf(1.0 / RISE_HALVING_FRAMES);
        assert!((levels[6] / levels[5] - slow).abs() < 1e-4, "{levels:?}");
        // Motion on the objects' cells fills most of the frame: the median rises,
        // the trace away from them does not; the level rises by the slow step only.
        let mut n = NoiseLevel::new(1.0, 0);
        n.start(PixelType::F32);
        n.update_in(&frame(1.0), 64, 64, None, Some(&cells));
        let busy: Vec<f32> = (0..64 * 64)
            .map(|i| if i % 64 < 40 { 1000.0 } else { 1.0 })
            .collect();
        let up = n.update_in(&busy, 64, 64, None, Some(&cells));
        assert!((up - slow).abs() < 1e-4, "{up}");
    }

    #[test]
    fn a_float_stream_that_was_still_gets_a_level_once_noise_starts() {
        let mut n = NoiseLevel::new(1.0, 2);
        n.start(PixelType::F32);
        let flat = |v: f32| vec![v; 64 * 64];
        for _ in 0..4 {
            assert_eq!(n.update(&flat(0.0), 64, 64), 0.0);
        }
        // A level of 0 has no step to rise by: the estimate is taken as it comes.
        assert_eq!(n.update(&flat(2.0), 64, 64), 2.0);
    }

    /// A 64 x 64 trace: 1 on three pixels of five, `flicker` on the other two (columns
    /// `x % 5 >= 3`), and `moving` in the rows where `object_rows` holds.
    fn wide_null(flicker: f32, moving: f32, object_rows: impl Fn(usize) -> bool) -> Vec<f32> {
        (0..64 * 64)
            .map(|i| {
                let (y, x) = (i / 64, i % 64);
                match () {
                    _ if object_rows(y) => moving,
                    _ if x % 5 >= 3 => flicker,
                    _ => 1.0,
                }
            })
            .collect()
    }

    #[test]
    fn a_wide_null_away_from_objects_raises_the_level() {
        let level = |trace: &[f32], objects: Option<&ObjectCells>| {
            let mut n = NoiseLevel::new(1.0, 0);
            n.start(PixelType::F32);
            n.update_in(trace, 64, 64, None, objects)
        };
        let mut none = ObjectCells::default();
        none.reset(64, 64);
        // Flicker on two pixels of five: the median is the quiet pixels' level, the upper
        // quartile the flicker's; the level follows the quartile.
        let coded = wide_null(8.0, 0.0, |_| false);
        assert_eq!(level(&coded, None), 1.0);
        assert_eq!(level(&coded, Some(&none)), 8.0 / OBJECT_FREE_QUARTILE_RATIO);
        // A narrow null (the quartile near the median) keeps the median's level.
        let white = wide_null(1.2, 0.0, |_| false);
        assert_eq!(level(&white, Some(&none)), 1.0);
        // Objects over a third of the frame: their trace does not count when marked, and
        // the level is the median's.
        let busy = wide_null(1.2, 500.0, |y| y < 24);
        let mut marked = none.clone();
        for (i, f) in marked.flags.iter_mut().enumerate() {
            *f = (i / marked.cols) * marked.stride < 24;
        }
        assert_eq!(level(&busy, Some(&marked)), level(&busy, None));
        assert!(level(&busy, Some(&none)) > 100.0);
        // Cells of another frame size are not used.
        let mut other = ObjectCells::default();
        other.reset(32, 32);
        assert_eq!(level(&coded, Some(&other)), 1.0);
    }

    #[test]
    fn a_frozen_frame_with_refreshed_blocks_raises_the_level_by_its_tail() {
        let level = |trace: &[f32], objects: &ObjectCells| {
            let mut n = NoiseLevel::new(1.0, 0);
            n.start(PixelType::F32);
            n.update_in(trace, 64, 64, None, Some(objects))
        };
        // A codec freezes most of the frame (a trace of 0: float input, whose quantisation
        // floor is 0) and refreshes a block now and then: the median and the upper
        // quartile are the frozen level, the 99.9th percentile the refresh's.
        let refreshed = |y: usize, x: usize| y < 4 && x < 4;
        let coded: Vec<f32> = (0..64 * 64)
            .map(|i| if refreshed(i / 64, i % 64) { 9.0 } else { 0.0 })
            .collect();
        let mut cells = ObjectCells::default();
        cells.reset(64, 64);
        assert_eq!(level(&coded, &cells), 0.0);
        cells.tail = true;
        assert_eq!(level(&coded, &cells), 9.0 / OBJECT_FREE_TAIL_RATIO);
        // With no window frozen (a sensor's noise), the same tail is that of something
        // moving beyond the objects' cells: the median decides.
        let moving: Vec<f32> = coded.iter().map(|&v| v.max(1.0)).collect();
        assert_eq!(level(&moving, &cells), 1.0);
        // Where the refreshed block holds an object, it does not count.
        for (i, f) in cells.flags.iter_mut().enumerate() {
            *f = refreshed(
                (i / cells.cols) * cells.stride,
                (i % cells.cols) * cells.stride,
            );
        }
        assert_eq!(level(&coded, &cells), 0.0);
    }

    #[test]
    fn integer_streams_have_a_quantisation_floor() {
        let mut n = NoiseLevel::new(0.06, 0);
        n.start(PixelType::U8);
        assert_eq!(n.update(&vec![0.0; 100], 10, 10), 0.06 / 12.0);
        n.start(PixelType::F32);
        assert_eq!(n.update(&vec![0.0; 100], 10, 10), 0.0);
        assert_eq!(n.sigma(), Some(0.0));
    }
}
