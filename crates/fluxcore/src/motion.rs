//! Motion from both sensors: the IR flux tensor's `FGM` joined by a flux tensor on the
//! visible frames, without the changes that only light makes.
//!
//! The paper detects motion on IR alone because visible motion includes moving cast
//! shadows, cloud shadows and illumination changes. IR alone misses what has no thermal
//! contrast: a person whose clothes are at the background's temperature, or whose contrast
//! fades. Here a second [`FluxTensor`] (automatic threshold) runs on the visible luminance
//! at `1 / rgb_scale` of the resolution, and a pixel it flags joins `FGM` unless the colour
//! change there is one that light alone makes: compared with a slow per-pixel background,
//! every channel is scaled by a similar factor (darker in a shadow, whose sky-lit blue
//! darkens a little less than red, or under a cloud; brighter when the sun comes back). An
//! object in grey on grey is taken for light too; IR is what finds it. Where the ground is
//! known, the union then keeps only the pixels whose colour or IR differs from it
//! ([`MotionConfig::background_match_sigmas`]): the flux tensor's windows reach beyond a
//! moving object, over ground that shows again. The mask so judged, specks aside, is grown
//! by a pixel (judged pixel by pixel it outlines objects exactly, and a contour needs an
//! outside to start from), and then post-processed like the IR one.
//!
//! The background is a running mean of the colour frames, updated (at rate
//! `background_rate`) only outside the fused mask, so moving objects do not enter it.
//! Where it is not known yet (where either detector sees motion in the first frame, until
//! the pixel is seen still), the nearest known background of the row, within the visible
//! detector's window span, stands in for it: an object in view from the start is found
//! from the start, a shadow in view from the start is still told by its colour.

use std::collections::VecDeque;

use ndarray::{Array2, ArrayView2, ArrayView3, ArrayViewMut2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dispatch;
use crate::error::{Error, Result};
use crate::flux::{FluxConfig, FluxFrame, FluxTensor, ObjectCells, Threshold};
use crate::frame::{ColorView, FrameView, Pixel, PixelType, Rect};
use crate::morphology::{
    dilate_square, pack_mask, packed_words, postprocess_packed, remove_small_then_dilate_packed,
    unpack, MorphScratch,
};

/// Which sensors the motion mask `FGM` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MotionSource {
    /// IR alone (the paper).
    Ir,
    /// The visible frames alone (shadows and light changes removed).
    Rgb,
    /// IR, joined by what the visible frames see move (when colour frames are given).
    #[default]
    Fused,
}

impl MotionSource {
    /// The names [`FromStr`](std::str::FromStr) takes.
    pub const NAMES: [&'static str; 3] = ["ir", "rgb", "fused"];
}

impl std::str::FromStr for MotionSource {
    type Err = Error;

    /// `ir`, `rgb` or `fused` (case-insensitive); the error lists them.
    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ir" => Ok(MotionSource::Ir),
            "rgb" => Ok(MotionSource::Rgb),
            "fused" => Ok(MotionSource::Fused),
            _ => Err(Error::Config(format!(
                "motion source must be one of {}, got {s:?}",
                MotionSource::NAMES.join(", ")
            ))),
        }
    }
}

/// Options of the visible-light motion and its fusion with IR.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionConfig {
    /// Where `FGM` comes from; `fused` and `rgb` need colour frames (`fused` without them
    /// is IR alone).
    pub source: MotionSource,
    /// The visible flux tensor runs on `rgb_scale x rgb_scale` blocks of the luminance
    /// (1 to 4): motion only needs to be found there, the contours find the outline.
    pub rgb_scale: usize,
    /// A visible change is light (a shadow, a cloud, the sun coming back), not an object,
    /// when every channel's ratio to the background is at least this ...
    pub light_min_ratio: f32,
    /// ... and at most this, ...
    pub light_max_ratio: f32,
    /// ... and the three ratios are within this factor of each other (light scales the
    /// channels alike; an object's colour does not).
    pub max_ratio_spread: f32,
    /// Rate of the running-mean colour background (per frame).
    pub background_rate: f32,
    /// A visible change that looks like light still joins `FGM` where the IR differs from
    /// its own running-mean background: where the mean of `IR - background` over the
    /// darkened pixels of the 7x7 window around it (at least 9) is beyond this many of its
    /// noise sigmas (the IR noise over the square root of their number). Only darkening
    /// changes are judged (every channel below 0.9 of the background): dark clothes on a
    /// light ground darken it as a shadow does, and a shadow leaves the IR as it was. 0
    /// turns the test off.
    pub ir_agreement_sigmas: f32,
    /// Where the background is known, a pixel of `FGM` stays in it only if its colour (the
    /// largest change of a channel, against one channel's noise sigma, or the spread of
    /// still ground about the background where that is over twice it: a codec's error) or
    /// its IR (against the spread of still ground's IR about its background; the IR
    /// detector's noise sigma where the last frame gave none) differs from the background by more than
    /// this many sigmas: the flux tensor's windows span several frames and pixels, so
    /// around a fast object they also mark ground that shows again. The mask so tightened,
    /// specks aside, is grown by a pixel, as the visible part alone is otherwise. 0 keeps
    /// `FGM` as the flux tensors give it; IR-only motion is never tightened.
    pub background_match_sigmas: f32,
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            source: MotionSource::Fused,
            rgb_scale: 2,
            light_min_ratio: 0.2,
            light_max_ratio: 3.0,
            max_ratio_spread: 1.35,
            background_rate: 0.02,
            ir_agreement_sigmas: 3.0,
            background_match_sigmas: 4.0,
        }
    }
}

impl MotionConfig {
    /// The paper's detector: IR alone.
    pub fn paper() -> Self {
        MotionConfig {
            source: MotionSource::Ir,
            ..MotionConfig::default()
        }
    }

    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        if !(1..=4).contains(&self.rgb_scale) {
            return Err(Error::Config(format!(
                "motion.rgb_scale must be 1 to 4, got {}",
                self.rgb_scale
            )));
        }
        let ratios = [
            ("light_min_ratio", self.light_min_ratio, 0.0, 1.0),
            ("light_max_ratio", self.light_max_ratio, 1.0, 100.0),
            ("max_ratio_spread", self.max_ratio_spread, 1.0, 10.0),
            ("background_rate", self.background_rate, 0.0, 1.0),
            ("ir_agreement_sigmas", self.ir_agreement_sigmas, 0.0, 100.0),
            (
                "background_match_sigmas",
                self.background_match_sigmas,
                0.0,
                100.0,
            ),
        ];
        for (name, v, lo, hi) in ratios {
            if !v.is_finite() || v < lo || v > hi {
                return Err(Error::Config(format!(
                    "motion.{name} must be between {lo} and {hi}, got {v}"
                )));
            }
        }
        if self.background_rate == 0.0 {
            return Err(Error::Config("motion.background_rate must be > 0".into()));
        }
        Ok(())
    }
}

/// The visible luminance at `1 / scale` resolution: sums of `R + 2G + B` over each block,
/// integer for 8-bit colour so that the detector's quantisation floor applies.
#[derive(Debug, Clone)]
enum Luma {
    U16(Array2<u16>),
    F32(Array2<f32>),
}

/// Visible-light motion and its fusion with the IR motion mask (the module docs).
#[derive(Debug, Clone)]
pub struct ColorMotion {
    cfg: MotionConfig,
    flux: FluxConfig,
    tensor: FluxTensor,
    luma: Option<Luma>,
    /// Pixel type of the stream's colour frames.
    rgb_type: Option<PixelType>,
    /// The visible detector's latest mask, `1 / scale` resolution.
    rgb_mask: Array2<bool>,
    /// Its results not yet fused at the end of a stream.
    tail: VecDeque<FluxFrame>,
    /// Running-mean background, `H x W x 3`, row-major.
    background: Vec<[f32; 3]>,
    /// Whether a pixel of the background has been seen outside `FGM` (before, it holds the
    /// first frame, which may show an object there).
    known: Vec<bool>,
    /// Running-mean IR background, `H x W` row-major, updated with the colour one (for
    /// [`MotionConfig::ir_agreement_sigmas`]); empty when no IR frame was given.
    ir_background: Vec<f32>,
    fused: Array2<bool>,
    /// Row-major copies of the IR mask and of `rgb_mask` for [`fuse`](ColorMotion::fuse)
    /// when they are not in standard layout (kept between frames, so no allocation then).
    ir_rows: Vec<bool>,
    seen_rows: Vec<bool>,
    /// The pixels of this frame whose visible change looks like a shadow's (darker, as
    /// light makes it), `H x W` row-major: the IR agreement judges them together.
    darkened: Vec<bool>,
    /// The pixels of this frame the tightening removed from `FGM`, `H x W` row-major.
    tightened: Vec<bool>,
    /// The IR background at the darkened pixels (where it is not known yet, that of the
    /// nearest known pixels of the row).
    ir_reference: Vec<f32>,
    /// The fused mask bit-packed for its post-processing, its visible part grown by
    /// [`VISIBLE_MARGIN`], and the IR mask ([`crate::morphology::pack_mask`]).
    fused_bits: Vec<u64>,
    visible_bits: Vec<u64>,
    ir_bits: Vec<u64>,
    /// The IR agreement's summed-area tables ([`agreement_tables`]).
    agreement_sum: Vec<f64>,
    agreement_count: Vec<u32>,
    morph: MorphScratch,
    /// `T` and noise of the visible detector's latest result.
    stats: (f32, f32),
    /// Frames fused in this stream.
    frames: usize,
    /// Where visible motion may join `FGM` (the IR pixels that see the colour frame),
    /// `H x W` row-major; every pixel when `None`.
    coverage: Option<Vec<bool>>,
    /// The region of interest, `H x W` row-major ([`set_roi`](ColorMotion::set_roi)).
    roi: Option<Vec<bool>>,
    /// A band of the fused mask's rows ORed, for [`mark_objects`](ColorMotion::mark_objects).
    object_any: Vec<u8>,
    /// The spread of one colour channel about the background on still ground, as a sigma
    /// ([`ground_spread`]); `None` when the last fused frame had too little of it.
    ground_sigma: Option<f32>,
    /// The same for the IR about its own background; `None` also without IR frames, and
    /// while still ground shows no change at all (the IR background has just been taken
    /// from the frame).
    ir_ground_sigma: Option<f32>,
    /// The samples of [`ground_spread`] (colour, IR), kept between frames.
    ground_samples: (Vec<f32>, Vec<f32>),
    /// How many pixels the region of interest and the coverage leave watched, where either
    /// is set.
    watched: Option<usize>,
}

/// Pixels added around the visible part of the fused mask.
const VISIBLE_MARGIN: usize = 1;

/// The background is updated on one row in this many per frame (the rows take turns),
/// at this many times the rate: it changes slowly, and this is the costliest pass.
const BACKGROUND_ROWS: usize = 4;

impl ColorMotion {
    /// The visible detector for IR settings `flux`: the same filters and windows (so the
    /// same latency), the automatic threshold, areas scaled to its resolution.
    ///
    /// # Errors
    /// [`Error::Config`] for a bad value of `cfg` or `flux`.
    pub fn new(cfg: MotionConfig, flux: &FluxConfig) -> Result<Self> {
        cfg.validate()?;
        let s = cfg.rgb_scale;
        let visible = FluxConfig {
            threshold: Threshold::Auto,
            closing_radius: flux.closing_radius.div_ceil(s),
            min_area: flux.min_area / (s * s),
            ..flux.clone()
        };
        Ok(ColorMotion {
            cfg,
            flux: flux.clone(),
            tensor: FluxTensor::new(visible)?,
            luma: None,
            rgb_type: None,
            rgb_mask: Array2::from_elem((0, 0), false),
            tail: VecDeque::new(),
            background: Vec::new(),
            known: Vec::new(),
            ir_background: Vec::new(),
            fused: Array2::from_elem((0, 0), false),
            ir_rows: Vec::new(),
            seen_rows: Vec::new(),
            darkened: Vec::new(),
            tightened: Vec::new(),
            ir_reference: Vec::new(),
            fused_bits: Vec::new(),
            visible_bits: Vec::new(),
            ir_bits: Vec::new(),
            agreement_sum: Vec::new(),
            agreement_count: Vec::new(),
            morph: MorphScratch::default(),
            stats: (0.0, 0.0),
            frames: 0,
            coverage: None,
            roi: None,
            object_any: Vec::new(),
            ground_sigma: None,
            ir_ground_sigma: None,
            ground_samples: (Vec::new(), Vec::new()),
            watched: None,
        })
    }

    /// Lets visible motion join `FGM` only where `coverage` (`H x W`, the IR frames' size)
    /// is true: the pixels that see the colour frame when it is warped onto the IR grid
    /// ([`crate::register::coverage`]); `None` for every pixel.
    pub fn set_coverage(&mut self, coverage: Option<ArrayView2<'_, bool>>) {
        self.coverage = coverage.map(|c| c.iter().copied().collect());
        self.count_watched();
    }

    /// Counts the pixels in both the region of interest and the coverage, where either is
    /// set (the ground's spread samples that many).
    fn count_watched(&mut self) {
        let (roi, coverage) = (self.roi.as_deref(), self.coverage.as_deref());
        self.watched = match (roi, coverage) {
            (None, None) => None,
            (Some(m), None) | (None, Some(m)) => Some(m.iter().filter(|&&v| v).count()),
            (Some(r), Some(c)) => Some(r.iter().zip(c).filter(|(&a, &b)| a && b).count()),
        };
    }

    /// Watches only the pixels where `roi` (`H x W`, the frames' size) is true, as
    /// [`FluxTensor::set_roi`] does: the visible detector freezes its `rgb_scale` blocks
    /// that hold no watched pixel, and the fused mask is false outside the region. Starts
    /// a new stream.
    ///
    /// # Errors
    /// [`Error::EmptyRoi`] when `roi` watches no pixel.
    pub fn set_roi(&mut self, roi: Option<ArrayView2<'_, bool>>) -> Result<()> {
        self.reset();
        let Some(roi) = roi else {
            self.roi = None;
            self.count_watched();
            return self.tensor.set_roi(None);
        };
        let (h, w) = roi.dim();
        let s = self.cfg.rgb_scale;
        let mut blocks = Array2::from_elem((h.div_ceil(s), w.div_ceil(s)), false);
        for ((y, x), &m) in roi.indexed_iter() {
            if m {
                blocks[(y / s, x / s)] = true;
            }
        }
        self.tensor.set_roi(Some(blocks.view()))?;
        self.roi = Some(roi.iter().copied().collect());
        self.count_watched();
        Ok(())
    }

    /// The options.
    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// `T` and the noise estimate of the visible detector's latest result (in its units:
    /// sums of `R + 2G + B` over `rgb_scale^2` pixels).
    pub fn visible_stats(&self) -> (f32, f32) {
        self.stats
    }

    /// One colour channel's noise sigma, from the visible detector's estimate for its
    /// luminance (a sum of `6 rgb_scale^2` channel values: `R + 2G + B` per pixel).
    fn channel_noise(&self) -> f32 {
        let s = self.cfg.rgb_scale as f32;
        self.stats.1 / (6.0 * s * s).sqrt()
    }

    /// How far one colour channel of still ground strays from its background, for the
    /// tightening: the sensor's noise, or the ground's spread where it is more than
    /// [`CODEC_SPREAD_RATIO`] times that (a codec's error, which the noise estimate, taken
    /// from changes in time, misses where the codec froze the frame).
    fn ground_noise(&self) -> f32 {
        ground_noise(self.channel_noise(), self.ground_sigma)
    }

    /// Checks that `rgb` can follow the stream's earlier colour frames (same pixel type).
    ///
    /// # Errors
    /// [`Error::DtypeMismatch`] for a frame of another type than the stream's first.
    pub fn check(&self, rgb: ColorView<'_>) -> Result<()> {
        if self.tensor.frames_in() == 0 {
            return Ok(());
        }
        match (&self.rgb_type, rgb.pixel_type()) {
            (Some(t), got) if *t != got => Err(Error::DtypeMismatch { expected: *t, got }),
            _ => Ok(()),
        }
    }

    /// Forgets the stream.
    pub fn reset(&mut self) {
        self.tensor.reset();
        self.tail.clear();
        self.background.clear();
        self.known.clear();
        self.ir_background.clear();
        self.fused = Array2::from_elem((0, 0), false);
        self.frames = 0;
        self.ground_sigma = None;
        self.ir_ground_sigma = None;
    }

    /// Feeds the newest colour frame; true when a visible result is ready (it comes with
    /// the IR detector's result of the same frame: the latencies are equal).
    ///
    /// # Errors
    /// The detector's errors for a frame of another size than the stream's.
    pub fn push(&mut self, rgb: ColorView<'_>) -> Result<bool> {
        self.check(rgb)?;
        self.rgb_type = Some(rgb.pixel_type());
        let (h, w) = rgb.dim();
        let s = self.cfg.rgb_scale;
        let dim = (h.div_ceil(s), w.div_ceil(s));
        let fits = match (&self.luma, &rgb) {
            (Some(Luma::U16(a)), ColorView::U8(_)) => a.dim() == dim,
            (Some(Luma::F32(a)), ColorView::U16(_) | ColorView::F32(_)) => a.dim() == dim,
            _ => false,
        };
        if !fits {
            self.luma = Some(match rgb {
                ColorView::U8(_) => Luma::U16(Array2::zeros(dim)),
                _ => Luma::F32(Array2::zeros(dim)),
            });
        }
        self.mark_objects(dim);
        let result = match (&mut self.luma, &rgb) {
            (Some(Luma::U16(out)), ColorView::U8(a)) => {
                match (a.as_slice(), out.as_slice_mut()) {
                    (Some(px), Some(o)) => block_luma_u8(px, h, w, s, o),
                    _ => block_luma(a, s, out.view_mut(), |v| v as u16)?,
                }
                self.tensor.push(FrameView::U16(out.view()))?
            }
            (Some(Luma::F32(out)), _) => {
                dispatch!(&rgb, a => block_luma(a, s, out.view_mut(), |v| v))?;
                self.tensor.push(FrameView::F32(out.view()))?
            }
            _ => return Err(Error::Config("internal: luminance buffer".into())),
        };
        Ok(match result {
            Some(r) => {
                if self.rgb_mask.dim() != r.mask.dim() {
                    self.rgb_mask = Array2::from_elem(r.mask.dim(), false);
                }
                self.rgb_mask.assign(&r.mask);
                self.stats = (r.threshold, r.noise_sigma);
                true
            }
            None => false,
        })
    }

    /// Tells the visible detector where the last fused mask has objects (on the cells of
    /// its threshold's sampling grid, grown by its windows' reach), so that its threshold
    /// also looks at the trace away from them. Nothing before the first fused frame.
    fn mark_objects(&mut self, dim: (usize, usize)) {
        let s = self.cfg.rgb_scale;
        if self.fused.is_empty() {
            return;
        }
        mark_object_cells(
            self.fused.view(),
            s,
            dim,
            self.tensor.object_cells(dim.0, dim.1),
            window_reach(&self.flux),
            &mut self.object_any,
            &mut self.morph,
        );
    }

    /// Tells the IR detector `ir` where the last fused mask has objects, as the visible
    /// detector is told before each frame, and lets its threshold also follow the tail of
    /// the trace away from them (IR sees no shadow move). Nothing before the first fused
    /// frame.
    pub(crate) fn mark_ir_objects(&mut self, ir: &mut FluxTensor, dim: (usize, usize)) {
        if self.fused.is_empty() {
            return;
        }
        let windows = window_reach(ir.config());
        let cells = ir.object_cells(dim.0, dim.1);
        mark_object_cells(
            self.fused.view(),
            1,
            dim,
            cells,
            windows,
            &mut self.object_any,
            &mut self.morph,
        );
        cells.tail = true;
    }

    /// What the colour background says of the frame last fused (see [`ColorHold`]); `None`
    /// before the first fused frame.
    pub(crate) fn hold(&self) -> Option<ColorHold<'_>> {
        if self.background.is_empty() {
            return None;
        }
        Some(ColorHold {
            background: &self.background,
            known: &self.known,
            test: self.object_test(),
        })
    }

    fn object_test(&self) -> ObjectTest {
        let noise = self.channel_noise();
        ObjectTest {
            light: LightTest::new(&self.cfg, noise),
            // The background is a running mean, so its own error is small beside the
            // frame's noise; half a grey level keeps noiseless input from holding on
            // rounding.
            min_change: (HOLD_SIGMAS * noise).max(0.5),
        }
    }

    /// Ends the visible stream: its remaining results wait for [`fuse_next`]'s calls.
    ///
    /// [`fuse_next`]: ColorMotion::fuse_next
    pub fn flush(&mut self) {
        self.tail.extend(self.tensor.flush());
    }

    /// Fuses the next result of the stream's end ([`flush`](ColorMotion::flush)) with the IR
    /// mask of the same frame; as [`fuse`](ColorMotion::fuse).
    pub fn fuse_next(
        &mut self,
        ir_mask: ArrayView2<'_, bool>,
        ir_t: Option<IrFrame<'_>>,
        rgb_t: ColorView<'_>,
    ) -> ArrayView2<'_, bool> {
        self.fuse_next_in_place(ir_mask, ir_t, rgb_t);
        self.fused.view()
    }

    /// `FGM` of the frame whose colour frame is `rgb_t` and whose IR mask is `ir_mask`,
    /// from the latest visible result; updates the backgrounds. With `ir_t`, the IR frame
    /// of the same instant, what looks like light joins `FGM` where the IR changed too
    /// ([`MotionConfig::ir_agreement_sigmas`]).
    pub fn fuse(
        &mut self,
        ir_mask: ArrayView2<'_, bool>,
        ir_t: Option<IrFrame<'_>>,
        rgb_t: ColorView<'_>,
    ) -> ArrayView2<'_, bool> {
        self.fuse_in_place(ir_mask, ir_t, rgb_t);
        self.fused.view()
    }

    /// The mask of the frame last fused, and the colour background's [`ColorHold`] test.
    pub(crate) fn fused_and_hold(&self) -> (ArrayView2<'_, bool>, Option<ColorHold<'_>>) {
        (self.fused.view(), self.hold())
    }

    /// [`fuse_next`](ColorMotion::fuse_next), leaving the mask in place.
    pub(crate) fn fuse_next_in_place(
        &mut self,
        ir_mask: ArrayView2<'_, bool>,
        ir_t: Option<IrFrame<'_>>,
        rgb_t: ColorView<'_>,
    ) {
        if let Some(r) = self.tail.pop_front() {
            self.stats = (r.threshold, r.noise_sigma);
            self.rgb_mask = r.mask;
        }
        self.fuse_in_place(ir_mask, ir_t, rgb_t);
    }

    /// [`fuse`](ColorMotion::fuse), leaving the mask in place.
    pub(crate) fn fuse_in_place(
        &mut self,
        ir_mask: ArrayView2<'_, bool>,
        ir_t: Option<IrFrame<'_>>,
        rgb_t: ColorView<'_>,
    ) {
        let (h, w) = ir_mask.dim();
        if self.fused.dim() != (h, w) {
            self.fused = Array2::from_elem((h, w), false);
        }
        if self.background.len() != h * w {
            self.background.clear();
            self.background.resize(h * w, [0.0; 3]);
            self.ground_sigma = None;
            self.ir_ground_sigma = None;
            dispatch!(&rgb_t, a => copy_background(a, &mut self.background));
        }
        let agree = self.cfg.ir_agreement_sigmas > 0.0;
        let source = self.cfg.source;
        let tighten = self.cfg.background_match_sigmas > 0.0 && source != MotionSource::Ir;
        let ir_t = ir_t.filter(|f| (agree || tighten) && f.frame.dim() == (h, w));
        if let Some(f) = &ir_t {
            if self.ir_background.len() != h * w {
                self.ir_background.clear();
                let frame = f.frame;
                self.ir_background
                    .extend((0..h).flat_map(|y| (0..w).map(move |x| frame.value(y, x))));
            }
        }

        let light = LightTest::new(&self.cfg, self.channel_noise());
        let colour_limit = (self.cfg.background_match_sigmas * self.ground_noise()).max(0.5);
        let s = self.cfg.rgb_scale;
        let seen_width = self.rgb_mask.dim().1;
        let ir = row_major(ir_mask, &mut self.ir_rows);
        let seen_all = row_major(self.rgb_mask.view(), &mut self.seen_rows);
        let background = &self.background;
        let (coverage, roi) = (self.coverage.as_deref(), self.roi.as_deref());
        // Outside the colour frame's view or the region, visible motion is not evidence.
        let allowed = |i: usize| {
            coverage.is_none_or(|c| c.get(i) == Some(&true))
                && roi.is_none_or(|r| r.get(i) == Some(&true))
        };
        let judged = agree && ir_t.is_some();
        // An object's visible blob spreads about half the detector's windows beyond it:
        // known ground within their span is beside the object, farther ground may be another
        // part of the scene (or lie beyond a wide light change such as a cloud's shadow).
        let reach = (self.flux.n_as + self.flux.n_ds) * s;
        let mean3 = |l: [f32; 3], r: [f32; 3]| [0, 1, 2].map(|c| 0.5 * (l[c] + r[c]));
        let mean = |l: f32, r: f32| 0.5 * (l + r);
        if self.known.len() != h * w {
            // The first frame's background is unknown wherever either sensor sees motion.
            self.known.clear();
            self.known.extend((0..h * w).map(|i| {
                let (y, x) = (i / w, i % w);
                let seen = seen_all.get((y / s) * seen_width + x / s) == Some(&true);
                ir.get(i) != Some(&true) && !(seen && source != MotionSource::Ir)
            }));
        }
        let known = &self.known;
        if self.darkened.len() != h * w {
            self.darkened.clear();
            self.darkened.resize(h * w, false);
            self.tightened.clear();
            self.tightened.resize(h * w, false);
            self.ir_reference.clear();
            self.ir_reference.resize(h * w, 0.0);
        }
        // Tightened, the IR part of the mask has lost its windows' margin too, so the margin
        // goes around all of it.
        let only_visible = source == MotionSource::Rgb || tighten;
        let sigmas = self.cfg.background_match_sigmas;
        // With `ir_t`, the IR background was sized to the frame above.
        let ground_match = tighten.then_some(GroundMatch {
            colour: &self.background,
            known: &self.known,
            ir_background: &self.ir_background,
            coverage: self.coverage.as_deref(),
            colour_limit,
            ir_limit: ir_t.as_ref().map_or(0.0, |f| {
                (sigmas * self.ir_ground_sigma.unwrap_or(f.noise_sigma)).max(0.5)
            }),
            ir_mask: ir,
            ir: ir_t.as_ref().map(|f| f.frame),
        });
        let mut changes = Changes::default();
        if let Some(fused) = self.fused.as_slice_mut() {
            let darkened = &mut self.darkened;
            let tightened = &mut self.tightened;
            let ir_reference = &mut self.ir_reference;
            let ir_background = &self.ir_background;
            changes = dispatch!(&rgb_t, a => {
                let a = contiguous(a);
                fused
                    .par_chunks_mut(w)
                    .zip(darkened.par_chunks_mut(w).zip(ir_reference.par_chunks_mut(w)))
                    .zip(background.par_chunks(w).zip(known.par_chunks(w)))
                    .zip(tightened.par_chunks_mut(w))
                    .enumerate()
                    .map(|(y, (((row, (dark, ir_ref)), (bg, known)), removed))| {
                        let mut c = Changes::default();
                        dark.fill(false);
                        removed.fill(false);
                        let ir = ir.get(y * w..(y + 1) * w).unwrap_or(&[]);
                        let seen = seen_all
                            .get((y / s) * seen_width..(y / s + 1) * seen_width)
                            .unwrap_or(&[]);
                        let mut judge_visible = source != MotionSource::Ir;
                        if source != MotionSource::Rgb && row.len() == ir.len() {
                            row.copy_from_slice(ir);
                            judge_visible &= seen.contains(&true);
                        }
                        if judge_visible {
                            let mut ground = RowGround::new(known, reach);
                            let ir_bg = ir_background.get(y * w..(y + 1) * w).unwrap_or(&[]);
                            // Only the blocks the visible detector flagged need the light test.
                            let blocks = row.chunks_mut(s).zip(dark.chunks_mut(s));
                            let blocks = blocks.zip(ir_ref.chunks_mut(s)).zip(ir.chunks(s));
                            for (bx, ((((out, dark), ir_ref), ir), &seen)) in
                                blocks.zip(seen).enumerate()
                            {
                                if !seen {
                                    if source == MotionSource::Rgb {
                                        out.fill(false);
                                        c.added += ir.iter().filter(|&&i| i).count();
                                    }
                                    continue;
                                }
                                let cells =
                                    out.iter_mut().zip(dark.iter_mut()).zip(ir_ref.iter_mut());
                                for (k, (((o, d), ir_r), &i)) in cells.zip(ir).enumerate() {
                                    let x = bx * s + k;
                                    let now = a.at(y, x);
                                    let ok = allowed(y * w + x);
                                    // Where the ground behind is not known yet (objects in
                                    // view at the start), the nearest known ground of the
                                    // row stands in for it; without any, nothing is judged
                                    // an object.
                                    let (reference, ir_reference) = match known.get(x) {
                                        Some(true) => (Some(bg[x]), ir_bg.get(x).copied()),
                                        _ => {
                                            let near = ground.near(x);
                                            (mean_of(bg, near, mean3), mean_of(ir_bg, near, mean))
                                        }
                                    };
                                    let light = reference.is_none_or(|r| light.is_light(now, r));
                                    *d = ok
                                        && light
                                        && judged
                                        && ir_reference.is_some()
                                        && reference.is_some_and(|r| darker(now, r));
                                    *ir_r = ir_reference.unwrap_or(0.0);
                                    if *d {
                                        c.darkened = with_pixel(c.darkened, y, x);
                                    }
                                    let visible = ok && !light;
                                    *o = match source {
                                        MotionSource::Ir => i,
                                        MotionSource::Rgb => visible,
                                        MotionSource::Fused => i || visible,
                                    };
                                    c.added += usize::from(*o != i);
                                }
                            }
                        }
                        if let Some(g) = &ground_match {
                            for (x, (o, r)) in row.iter_mut().zip(removed).enumerate() {
                                if *o && g.matches(&a, y, x, w) {
                                    *o = false;
                                    *r = true;
                                    c.removed += 1;
                                }
                            }
                        }
                        c
                    })
                    .reduce(Changes::default, Changes::merge)
            });
        }
        if let (Some(f), Some(span)) = (&ir_t, changes.darkened) {
            // Every window the agreement reads around a darkened pixel.
            let window = span.expand_clipped(AGREEMENT_RADIUS, h, w);
            let tables = (&mut self.agreement_sum, &mut self.agreement_count);
            let sampled = (&self.darkened[..], ir, &self.ir_reference[..]);
            agreement_tables(f.frame, sampled, w, window, tables);
            let g = IrAgreement {
                sum: &self.agreement_sum,
                count: &self.agreement_count,
                sigmas: self.cfg.ir_agreement_sigmas * f.noise_sigma,
                window,
            };
            if let Some(fused) = self.fused.as_slice_mut() {
                let darkened = &self.darkened;
                let rows = span.y0 * w..span.y1 * w;
                let agreed = dispatch!(&rgb_t, a => {
                    let a = contiguous(a);
                    fused[rows.clone()]
                        .par_chunks_mut(w)
                        .zip(darkened[rows].par_chunks(w))
                        .enumerate()
                        .map(|(dy, (row, dark))| {
                            let y = span.y0 + dy;
                            let mut c = Changes::default();
                            let cols = span.x0..span.x1;
                            for (x, (o, &d)) in cols
                                .clone()
                                .zip(row[cols.clone()].iter_mut().zip(&dark[cols]))
                            {
                                if !d || *o || !g.differs(y, x) {
                                    continue;
                                }
                                c.added += 1;
                                // Tightened at once, as every pixel of the mask is.
                                if ground_match.as_ref().is_some_and(|m| m.matches(&a, y, x, w)) {
                                    c.removed += 1;
                                    continue;
                                }
                                *o = true;
                            }
                            c
                        })
                        .reduce(Changes::default, Changes::merge)
                });
                changes = changes.merge(agreed);
            }
        }
        // Both masks were post-processed already; a union that differs from the IR mask
        // only needs its holes and specks removed.
        if let (true, Some(fused)) = (changes.any(), self.fused.as_slice_mut()) {
            pack_mask(fused, w, h, &mut self.fused_bits);
            // The visible pixels are judged one by one, so they outline an object exactly,
            // where the IR flux's windows leave a margin: a pixel more around them gives the
            // contour an outside to start from, and so an edge to stop on.
            let m = VISIBLE_MARGIN;
            self.visible_bits.clone_from(&self.fused_bits);
            if !only_visible {
                pack_mask(ir, w, h, &mut self.ir_bits);
                let bits = self.visible_bits.iter_mut().zip(&self.ir_bits);
                bits.for_each(|(v, &i)| *v &= !i);
            }
            // Specks are not grown: a margin would carry them past `min_area`.
            let min_area = self.flux.min_area;
            remove_small_then_dilate_packed(
                &mut self.visible_bits,
                w,
                h,
                min_area,
                m,
                &mut self.morph,
            );
            // As visible motion does, a margin pixel joins unless its change is light's
            // (judged against the row's known ground where its own is not known yet).
            let (known, background) = (&self.known[..], &self.background[..]);
            let words = packed_words(w);
            let fused_bits = &mut self.fused_bits;
            let grown = &self.visible_bits;
            dispatch!(&rgb_t, a => {
                let a = contiguous(a);
                for y in 0..h {
                    let known = known.get(y * w..(y + 1) * w).unwrap_or(&[]);
                    let bg = background.get(y * w..(y + 1) * w).unwrap_or(&[]);
                    let mut ground = RowGround::new(known, reach);
                    let words = y * words..(y + 1) * words;
                    let out = fused_bits.get_mut(words.clone()).unwrap_or(&mut []);
                    let grown = grown.get(words).unwrap_or(&[]);
                    if grown.iter().all(|&g| g == 0) {
                        continue;
                    }
                    for (k, (o, &g)) in out.iter_mut().zip(grown).enumerate() {
                        let mut margin = g & !*o;
                        while margin != 0 {
                            let bit = margin.trailing_zeros() as usize;
                            margin &= margin - 1;
                            let x = 64 * k + bit;
                            if x >= w {
                                break;
                            }
                            let reference = match known.get(x) {
                                Some(true) => bg.get(x).copied(),
                                _ => mean_of(bg, ground.near(x), mean3),
                            };
                            let now = a.at(y, x);
                            let lit = reference.is_some_and(|r| {
                                largest_change(now, r) > colour_limit && light.is_light(now, r)
                            });
                            if !lit {
                                *o |= 1 << bit;
                            }
                        }
                    }
                }
            });
            let (fill, min_area) = (self.flux.fill_holes, self.flux.min_area);
            postprocess_packed(
                &mut self.fused_bits,
                w,
                h,
                0,
                fill,
                min_area,
                &mut self.morph,
            );
            unpack(&self.fused_bits, w, h, fused);
            if let Some(r) = &self.roi {
                fused.iter_mut().zip(r).for_each(|(m, &r)| *m &= r);
            }
        }
        let rate = self.cfg.background_rate;
        let fused = &self.fused;
        let phase = self.frames % BACKGROUND_ROWS;
        self.frames += 1;
        let test = self.object_test();
        if let Some(moving) = fused.as_slice() {
            // Only the tightening uses the ground's spread.
            if tighten {
                let ground = (&self.background[..], &self.known[..]);
                let still = (moving, &self.tightened[..]);
                let watched = (self.roi.as_deref(), self.coverage.as_deref(), self.watched);
                // `ground_spread` checks the IR frame's and background's sizes.
                let ir = ir_t.as_ref().map(|f| (f.frame, &self.ir_background[..]));
                let samples = &mut self.ground_samples;
                (self.ground_sigma, self.ir_ground_sigma) = dispatch!(&rgb_t, a => {
                    ground_spread(a, ir, ground, still, watched, phase, samples)
                });
            }
            let ir = ir_t
                .as_ref()
                .filter(|_| self.known.len() == h * w && self.ir_background.len() == h * w)
                .map(|f| (f.frame, &mut self.ir_background[..]));
            let model = (&mut self.background[..], &mut self.known[..]);
            dispatch!(&rgb_t, a => update_backgrounds(a, ir, moving, (rate, test), phase, model));
        }
    }
}

/// How far, in its own pixels, a detector's windows carry an object's trace.
pub(crate) fn window_reach(flux: &FluxConfig) -> usize {
    flux.n_as / 2 + flux.n_ds / 2
}

/// Marks on `cells` (a detector's object cells, for its `dim` input, `1 / s` of `mask`'s
/// resolution) where `mask` has objects, grown by the reach of the detector's windows
/// (`windows`, its [`window_reach`]). Nothing when `mask` is empty or of another size.
pub(crate) fn mark_object_cells(
    mask: ArrayView2<'_, bool>,
    s: usize,
    dim: (usize, usize),
    cells: &mut ObjectCells,
    windows: usize,
    any: &mut Vec<u8>,
    morph: &mut MorphScratch,
) {
    let (h, w) = mask.dim();
    let Some(mask) = mask.to_slice().filter(|f| !f.is_empty()) else {
        return;
    };
    let (dh, dw) = dim;
    if h.div_ceil(s) != dh || w.div_ceil(s) != dw {
        return;
    }
    if !cells.fits(dh, dw) {
        cells.reset(dh, dw);
    }
    let (rows, cols, side) = (cells.rows, cells.cols, cells.stride * s);
    let flags = &mut cells.flags;
    // A cell with an object pixel: the OR of its rows (as bytes, a vectorised loop),
    // then of its columns.
    for (cy, band) in mask.chunks(side * w).enumerate() {
        any.clear();
        any.resize(w, 0);
        for row in band.chunks_exact(w) {
            for (a, &m) in any.iter_mut().zip(row) {
                *a |= u8::from(m);
            }
        }
        let Some(out) = flags.get_mut(cy * cols..(cy + 1) * cols) else {
            continue;
        };
        for (o, px) in out.iter_mut().zip(any.chunks(side)) {
            *o = px.iter().fold(0, |a, &b| a | b) != 0;
        }
    }
    // Grown by the reach of the detector's windows (in its own pixels), rounded up to cells.
    let reach = windows.div_ceil(side / s);
    if let Ok(grid) = ArrayViewMut2::from_shape((rows, cols), flags.as_mut_slice()) {
        dilate_square(grid, reach, morph);
    }
}

/// The tightening ([`MotionConfig::background_match_sigmas`]): whether a pixel of the fused
/// mask shows its known ground, colour and IR alike, and so leaves the mask. Where the
/// ground is not known yet (judged against the row's known ground, as the light test is,
/// vehicles in view from the start fell apart), and outside the colour frame's `coverage`,
/// nothing is removed.
#[derive(Clone, Copy)]
struct GroundMatch<'a, 'f> {
    /// The backgrounds, `H x W` row-major each: colour, whether each pixel's ground has
    /// been seen, IR (empty without IR frames).
    colour: &'a [[f32; 3]],
    known: &'a [bool],
    ir_background: &'a [f32],
    /// The pixels that see the colour frame (every one when `None`).
    coverage: Option<&'a [bool]>,
    /// The largest channel change, and the IR change, that still match.
    colour_limit: f32,
    ir_limit: f32,
    /// Without the IR frame, what the IR detector marked stays.
    ir_mask: &'a [bool],
    ir: Option<FrameView<'f>>,
}

impl GroundMatch<'_, '_> {
    /// For pixel `(y, x)` of a frame `width` wide whose colour frame is `rows`.
    #[inline]
    fn matches<P: Pixel>(&self, rows: &Rows<'_, '_, P>, y: usize, x: usize, width: usize) -> bool {
        let i = y * width + x;
        let (Some(true), Some(&bg)) = (self.known.get(i), self.colour.get(i)) else {
            return false;
        };
        if self.coverage.is_some_and(|c| c.get(i) != Some(&true)) {
            return false;
        }
        if largest_change(rows.at(y, x), bg) > self.colour_limit {
            return false;
        }
        let ir_differs = match (&self.ir, self.ir_background.get(i)) {
            (Some(f), Some(&b)) => (f.value(y, x) - b).abs() > self.ir_limit,
            _ => self.ir_mask.get(i) == Some(&true),
        };
        !ir_differs
    }
}

/// What a pass of the fusion changed in the mask, and where.
#[derive(Debug, Clone, Copy, Default)]
struct Changes {
    /// Pixels that differ from the IR mask (set by visible motion or the IR agreement, or
    /// cleared with visible motion alone).
    added: usize,
    /// Pixels the tightening removed.
    removed: usize,
    /// The smallest window holding every darkened pixel.
    darkened: Option<Rect>,
}

impl Changes {
    fn merge(self, other: Changes) -> Changes {
        let union = |a: Option<Rect>, b: Option<Rect>| match (a, b) {
            (Some(a), Some(b)) => Some(a.union(&b)),
            (a, b) => a.or(b),
        };
        Changes {
            added: self.added + other.added,
            removed: self.removed + other.removed,
            darkened: union(self.darkened, other.darkened),
        }
    }

    fn any(&self) -> bool {
        self.added > 0 || self.removed > 0
    }
}

/// `window` grown to hold pixel `(y, x)`.
fn with_pixel(window: Option<Rect>, y: usize, x: usize) -> Option<Rect> {
    let here = Rect {
        y0: y,
        x0: x,
        y1: y + 1,
        x1: x + 1,
    };
    Some(window.map_or(here, |r| r.union(&here)))
}

/// An IR frame and the noise sigma the detector estimated for it, for the IR agreement of
/// the fusion ([`MotionConfig::ir_agreement_sigmas`]).
#[derive(Debug, Clone, Copy)]
pub struct IrFrame<'a> {
    /// The IR frame of the instant being fused.
    pub frame: FrameView<'a>,
    /// Its noise sigma (input units), e.g. the detector's estimate.
    pub noise_sigma: f32,
}

/// The known pixels nearest to a pixel in its row, left and right and at most `reach`
/// pixels away, for pixels visited left to right (each row read about twice).
struct RowGround<'r> {
    known: &'r [bool],
    reach: usize,
    /// The last known pixel left of the pixels visited so far, and where the scan for it
    /// stands.
    left: Option<usize>,
    scanned: usize,
    /// The first known pixel at or right of the last pixel asked for (the row's length
    /// when there is none); `None` before the first question.
    right: Option<usize>,
}

impl<'r> RowGround<'r> {
    fn new(known: &'r [bool], reach: usize) -> Self {
        RowGround {
            known,
            reach,
            left: None,
            scanned: 0,
            right: None,
        }
    }

    /// The nearest known pixels left and right of `x` within the reach, if any.
    fn near(&mut self, x: usize) -> (Option<usize>, Option<usize>) {
        let is_known = |i: usize| self.known.get(i) == Some(&true);
        while self.scanned < x {
            if is_known(self.scanned) {
                self.left = Some(self.scanned);
            }
            self.scanned += 1;
        }
        let n = self.known.len();
        if self.right.is_none_or(|r| r < x) {
            self.right = Some((x..n).find(|&i| is_known(i)).unwrap_or(n));
        }
        (
            self.left.filter(|&l| x - l <= self.reach),
            self.right.filter(|&r| r < n && r - x <= self.reach),
        )
    }
}

/// The mean of a row's values at two pixels, or the one that exists.
fn mean_of<T: Copy>(
    row: &[T],
    (a, b): (Option<usize>, Option<usize>),
    mean: impl Fn(T, T) -> T,
) -> Option<T> {
    match (a.and_then(|i| row.get(i)), b.and_then(|i| row.get(i))) {
        (Some(&l), Some(&r)) => Some(mean(l, r)),
        (one, other) => one.or(other).copied(),
    }
}

/// The largest of the three channels' changes from `bg` to `now`.
fn largest_change(now: [f32; 3], bg: [f32; 3]) -> f32 {
    (0..3).fold(0.0f32, |m, c| m.max((now[c] - bg[c]).abs()))
}

/// Whether every channel of `now` is darker than the background's (a shadow's change).
fn darker(now: [f32; 3], bg: [f32; 3]) -> bool {
    now.iter().zip(bg).all(|(&n, b)| n + 1.0 < 0.9 * (b + 1.0))
}

/// Half the window of the IR agreement: 7x7 pixels.
const AGREEMENT_RADIUS: usize = 3;
/// Fewest darkened pixels in the window for a verdict.
const AGREEMENT_MIN_PIXELS: usize = 9;

/// Whether the IR at the darkened pixels around a pixel differs from the IR background
/// (the noise of a mean of `n` pixels being `sigma / sqrt(n)`). Only the darkened pixels
/// are sampled: a leg two pixels wide is most of its darkened neighbours but a small part
/// of its window, whose ground would dilute the leg's contrast.
struct IrAgreement<'b> {
    /// Summed-area tables, `(H + 1) x (W + 1)`, of `IR - background` and of the count over
    /// the sampled pixels ([`agreement_tables`]).
    sum: &'b [f64],
    count: &'b [u32],
    /// [`MotionConfig::ir_agreement_sigmas`] times the frame's noise sigma.
    sigmas: f32,
    /// The part of the frame the tables cover (the windows around every darkened pixel).
    window: Rect,
}

impl IrAgreement<'_> {
    /// For a pixel whose window lies in [`IrAgreement::window`] (any darkened one).
    fn differs(&self, y: usize, x: usize) -> bool {
        let (r, b) = (AGREEMENT_RADIUS, self.window);
        // The window in the tables' coordinates.
        let (y0, y1) = (
            y.saturating_sub(r).max(b.y0) - b.y0,
            (y + r + 1).min(b.y1) - b.y0,
        );
        let (x0, x1) = (
            x.saturating_sub(r).max(b.x0) - b.x0,
            (x + r + 1).min(b.x1) - b.x0,
        );
        let st = b.x1 - b.x0 + 1;
        let at = |t: &[f64], y: usize, x: usize| t.get(y * st + x).copied().unwrap_or(0.0);
        let n_at = |y: usize, x: usize| self.count.get(y * st + x).copied().unwrap_or(0);
        let sum = at(self.sum, y1, x1) - at(self.sum, y0, x1) - at(self.sum, y1, x0)
            + at(self.sum, y0, x0);
        let n = (n_at(y1, x1) + n_at(y0, x0)).saturating_sub(n_at(y0, x1) + n_at(y1, x0)) as usize;
        n >= AGREEMENT_MIN_PIXELS && (sum / n as f64).abs() as f32 > self.sigmas / (n as f32).sqrt()
    }
}

/// Summed-area tables of `IR - reference` and of the count over the sampled pixels of
/// `window`: the darkened ones outside the IR motion mask (next to a warm object that IR
/// sees move, a shadow would borrow the object's contrast). Each is `(h + 1) x (w + 1)` for
/// the window's `h x w`, row 0 and column 0 zero; `width` is the frame's.
fn agreement_tables(
    frame: FrameView<'_>,
    (darkened, ir_mask, reference): (&[bool], &[bool], &[f32]),
    width: usize,
    window: Rect,
    (sum, count): (&mut Vec<f64>, &mut Vec<u32>),
) {
    let (wh, ww) = (window.y1 - window.y0, window.x1 - window.x0);
    let st = ww + 1;
    let len = st * (wh + 1);
    // Sized once for the largest window; every entry used but row 0 and column 0, which
    // are zeroed here, is written below.
    if sum.len() < len {
        sum.resize(len, 0.0);
        count.resize(len, 0);
    }
    let (sum, count) = (&mut sum[..len], &mut count[..len]);
    sum[..st].fill(0.0);
    count[..st].fill(0);
    sum.par_chunks_mut(st)
        .zip(count.par_chunks_mut(st))
        .skip(1)
        .enumerate()
        .for_each(|(dy, (s_row, n_row))| {
            let y = window.y0 + dy;
            let (mut s, mut n) = (0.0f64, 0u32);
            s_row[0] = 0.0;
            n_row[0] = 0;
            for (dx, x) in (window.x0..window.x1).enumerate() {
                let i = y * width + x;
                let sampled = darkened.get(i) == Some(&true) && ir_mask.get(i) == Some(&false);
                if let (true, Some(&b)) = (sampled, reference.get(i)) {
                    s += f64::from(frame.value(y, x) - b);
                    n += 1;
                }
                s_row[dx + 1] = s;
                n_row[dx + 1] = n;
            }
        });
    accumulate_columns(sum, st);
    accumulate_columns(count, st);
}

/// Adds each row of a row-major table of rows `stride` long to the next: row sums become
/// the summed-area table.
fn accumulate_columns<T: Copy + std::ops::AddAssign>(table: &mut [T], stride: usize) {
    for y in 1..table.len() / stride.max(1) {
        let (done, rest) = table.split_at_mut(y * stride);
        let prev = &done[(y - 1) * stride..];
        rest.iter_mut().zip(prev).for_each(|(c, &p)| *c += p);
    }
}

/// The values of `m` in row-major order: its own slice in standard layout, else a copy in
/// `scratch` (which keeps its allocation from call to call).
fn row_major<'r, 'v: 'r>(m: ArrayView2<'v, bool>, scratch: &'r mut Vec<bool>) -> &'r [bool] {
    if let Some(rows) = m.to_slice() {
        return rows;
    }
    scratch.clear();
    scratch.extend(m.iter().copied());
    scratch
}

/// About this many colour channel values (a third as many IR values) are sampled per
/// frame for the ground's spread, whatever the frame's size (the median of a thousand is
/// within 4 % of the whole frame's).
const GROUND_SAMPLES: usize = 1024;
/// Fewest colour channel values for an estimate ...
const GROUND_MIN_SAMPLES: usize = 64;
/// ... and fewest IR values: the IR's 95th percentile then rests on at least 6.
const IR_GROUND_MIN_SAMPLES: usize = 120;
/// The median absolute deviation of Gaussian noise times this is its sigma.
const MAD_TO_SIGMA: f32 = 1.4826;

/// A ground whose spread about the background is more than this many times the sensor's
/// noise shows a codec's error: the background's own noise (it starts as the first frame)
/// makes white noise's spread up to 1.7 times its sigma.
const CODEC_SPREAD_RATIO: f32 = 2.0;

/// The IR's spread is that of Gaussian noise with the same 95th percentile of absolute
/// values (this quantile, as a fraction): a codec's error is heavy-tailed, and the
/// tightening's limit is about its tail. It replaces the IR detector's noise sigma in the
/// limit: that one comes from the threshold's level, which on coded video follows the
/// codec's refreshes of frozen blocks (several times the error of a pixel of still ground).
const IR_SPREAD_QUANTILE: (usize, usize) = (19, 20);
/// The 95th percentile of the absolute value of Gaussian noise, in sigmas.
const IR_SPREAD_Z: f32 = 1.96;

/// [`ColorMotion::ground_noise`] for a channel noise sigma `noise` and the ground's
/// `spread` ([`ground_spread`]).
fn ground_noise(noise: f32, spread: Option<f32>) -> f32 {
    match spread {
        Some(g) if g > CODEC_SPREAD_RATIO * noise => g,
        _ => noise,
    }
}

/// The spread about their backgrounds of one colour channel and, with `ir` (the IR frame
/// and its background), of the IR, where the ground is known and still (not in `moving`,
/// and not `tightened`: what the tightening removed matched the background by the limit
/// this spread sets, and would feed it) and watched (in `roi` and the colour frame's
/// `coverage`, where given, `watched` of them: nothing outside changes the mask inside),
/// on a sparse grid of the rows updated this frame ([`GROUND_SAMPLES`]). The colour's is
/// [`MAD_TO_SIGMA`] times the median absolute difference (the three channels pooled); the
/// IR's that of Gaussian noise with the same [`IR_SPREAD_QUANTILE`] (none where it is 0:
/// still ground that shows no change at all says nothing of the IR's noise). Changes that darken or brighten every channel by a tenth or
/// more are light (a cloud's shadow the background has not followed yet), not noise, and
/// are left out.
fn ground_spread<P: Pixel>(
    a: &ArrayView3<'_, P>,
    ir: Option<(FrameView<'_>, &[f32])>,
    (bg, known): (&[[f32; 3]], &[bool]),
    (moving, tightened): (&[bool], &[bool]),
    (roi, coverage, watched): (Option<&[bool]>, Option<&[bool]>, Option<usize>),
    phase: usize,
    (samples, ir_samples): &mut (Vec<f32>, Vec<f32>),
) -> (Option<f32>, Option<f32>) {
    let (h, w) = (a.dim().0, a.dim().1);
    let rows = contiguous(a);
    let ir = ir.filter(|(f, ir_bg)| f.dim() == (h, w) && ir_bg.len() == h * w);
    samples.clear();
    ir_samples.clear();
    // The grid is as dense as the watched pixels need for the samples' number.
    let pixels = match watched {
        Some(n) => n.div_ceil(BACKGROUND_ROWS),
        None => h.div_ceil(BACKGROUND_ROWS) * w,
    };
    let step = (pixels * 3 / GROUND_SAMPLES).max(1);
    for y in (phase..h).step_by(BACKGROUND_ROWS) {
        // Each row starts elsewhere, so that the samples do not line up in columns.
        let offset = (y / BACKGROUND_ROWS * 7) % step;
        for x in (offset..w).step_by(step) {
            let i = y * w + x;
            let watched = |m: Option<&[bool]>| m.is_none_or(|m| m.get(i) == Some(&true));
            let still = known.get(i) == Some(&true) && moving.get(i) == Some(&false);
            let still = still && tightened.get(i) != Some(&true);
            let still = still && watched(roi) && watched(coverage);
            let Some(&b) = bg.get(i).filter(|_| still) else {
                continue;
            };
            let now = rows.at(y, x);
            if darker(now, b) || darker(b, now) {
                continue;
            }
            samples.extend((0..3).map(|c| (now[c] - b[c]).abs()));
            if let Some((f, ir_bg)) = &ir {
                if let Some(&v) = ir_bg.get(i) {
                    ir_samples.push((f.value(y, x) - v).abs());
                }
            }
        }
    }
    let colour = sampled_quantile(samples, (1, 2), GROUND_MIN_SAMPLES).map(|m| MAD_TO_SIGMA * m);
    let ir = sampled_quantile(ir_samples, IR_SPREAD_QUANTILE, IR_GROUND_MIN_SAMPLES)
        .filter(|&q| q > 0.0)
        .map(|q| q / IR_SPREAD_Z);
    (colour, ir)
}

/// The value of rank `floor(n * num / den)` (0-based) of the `n` `samples` (reordered),
/// when there are at least `least` of them and it is finite.
fn sampled_quantile(samples: &mut [f32], (num, den): (usize, usize), least: usize) -> Option<f32> {
    if samples.len() < least.max(1) || den == 0 {
        return None;
    }
    let k = (samples.len() * num / den).min(samples.len() - 1);
    let (_, q, _) = samples.select_nth_unstable_by(k, f32::total_cmp);
    Some(*q).filter(|v| v.is_finite())
}

/// Rate (per update of a row) at which a still pixel that differs from the background as
/// an object does is learnt: a few updates.
const GHOST_RATE: f32 = 0.25;

/// A colour change from the background larger than this many channel noise sigmas is an
/// object's (unless light made it): rare enough in noise that the contour is not held by it.
const HOLD_SIGMAS: f32 = 4.0;

/// The colour background of a frame and the test of what differs from it: a pixel whose
/// colour has changed by more than noise, and not the way light changes it, shows
/// something that is not the background. The segmentation's contours do not cross such
/// pixels (FTSG's lesson: motion finds the objects, a background model outlines them).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ColorHold<'a> {
    background: &'a [[f32; 3]],
    known: &'a [bool],
    test: ObjectTest,
}

/// Whether a colour differs from the background's as an object's does: by more than
/// noise, and not as light changes it.
#[derive(Debug, Clone, Copy)]
struct ObjectTest {
    light: LightTest,
    min_change: f32,
}

impl ObjectTest {
    #[inline]
    fn differs(&self, now: [f32; 3], bg: [f32; 3]) -> bool {
        largest_change(now, bg) > self.min_change && !self.light.is_light(now, bg)
    }
}

impl ColorHold<'_> {
    /// Whether colour `now` at image index `i` differs from the background there as an
    /// object does.
    #[inline]
    pub(crate) fn holds(&self, i: usize, now: [f32; 3]) -> bool {
        let (Some(&bg), Some(true)) = (self.background.get(i), self.known.get(i)) else {
            return false;
        };
        self.test.differs(now, bg)
    }

    /// Sets `speed` (row-major over `rect` of a frame `width` wide) to 0 where `rgb`
    /// [`holds`](ColorHold::holds).
    pub(crate) fn stop(&self, rgb: ColorView<'_>, rect: Rect, width: usize, speed: &mut [f32]) {
        dispatch!(&rgb, a => {
            let rows = contiguous(a);
            let rw = rect.width();
            for (y, out) in (rect.y0..rect.y1).zip(speed.chunks_exact_mut(rw.max(1))) {
                for (x, s) in (rect.x0..rect.x1).zip(out.iter_mut()) {
                    if self.holds(y * width + x, rows.at(y, x)) {
                        *s = 0.0;
                    }
                }
            }
        });
    }
}

/// How many noise sigmas a channel's ratio to the background may be off when the spread
/// of the three ratios is judged: dark channels are noisy ratios.
const LIGHT_NOISE_SIGMAS: f32 = 1.0;
/// The least change of two channels, one brightening and the other darkening, that makes a
/// change one of colour rather than of light (a camera's white balance drifts by less).
const MIXED_CHANGE: f32 = 0.04;

/// Whether a colour change is one that light alone makes (the module docs).
#[derive(Debug, Clone, Copy)]
struct LightTest {
    min: f32,
    max: f32,
    spread: f32,
    /// [`LIGHT_NOISE_SIGMAS`] times one channel's noise sigma.
    noise: f32,
}

impl LightTest {
    fn new(c: &MotionConfig, channel_noise: f32) -> Self {
        LightTest {
            min: c.light_min_ratio,
            max: c.light_max_ratio,
            spread: c.max_ratio_spread,
            noise: LIGHT_NOISE_SIGMAS * channel_noise,
        }
    }

    #[inline]
    fn is_light(&self, now: [f32; 3], bg: [f32; 3]) -> bool {
        // +1 keeps black background pixels from dividing by zero.
        let d = [0, 1, 2].map(|c| 1.0 / (bg[c] + 1.0));
        let r = [0, 1, 2].map(|c| (now[c] + 1.0) * d[c]);
        let lo = r[0].min(r[1]).min(r[2]);
        let hi = r[0].max(r[1]).max(r[2]);
        // The spread of the ratios, each moved towards the others by its noise.
        let e = d.map(|d| self.noise * d);
        let hi_low = (r[0] - e[0]).max(r[1] - e[1]).max(r[2] - e[2]);
        let lo_high = (r[0] + e[0]).min(r[1] + e[1]).min(r[2] + e[2]);
        // Light brightens or darkens every channel; one brighter and another darker is a
        // change of colour.
        let mixed = hi_low > 1.0 + MIXED_CHANGE && lo_high < 1.0 - MIXED_CHANGE;
        !mixed && hi_low <= self.spread * lo_high && lo >= self.min && hi <= self.max
    }
}

/// Rows of a colour frame, read through a slice when the frame is contiguous.
struct Rows<'v, 'a, P> {
    view: &'v ArrayView3<'a, P>,
    data: Option<&'v [P]>,
    width: usize,
}

fn contiguous<'v, 'a, P: Pixel>(view: &'v ArrayView3<'a, P>) -> Rows<'v, 'a, P> {
    Rows {
        data: view.as_slice(),
        width: view.dim().1,
        view,
    }
}

impl<P: Pixel> Rows<'_, '_, P> {
    /// The (R, G, B) pixel at row `y`, column `x`.
    #[inline]
    fn at(&self, y: usize, x: usize) -> [f32; 3] {
        let i = 3 * (self.width * y + x);
        match self.data.and_then(|d| d.get(i..i + 3)) {
            Some(p) => [p[0].to_f32(), p[1].to_f32(), p[2].to_f32()],
            None => [0, 1, 2].map(|c| self.view[(y, x, c)].to_f32()),
        }
    }
}

/// [`block_luma`] of a contiguous 8-bit frame, in integers.
fn block_luma_u8(px: &[u8], h: usize, w: usize, s: usize, out: &mut [u16]) {
    match s {
        1 => block_luma_u8_of::<1>(px, h, w, out),
        2 => block_luma_u8_of::<2>(px, h, w, out),
        3 => block_luma_u8_of::<3>(px, h, w, out),
        _ => block_luma_u8_of::<4>(px, h, w, out),
    }
}

/// [`block_luma_u8`] for blocks of `S x S` (at most 4: a block's sum, at most
/// `16 * 4 * 255`, fits a `u16`).
fn block_luma_u8_of<const S: usize>(px: &[u8], h: usize, w: usize, out: &mut [u16]) {
    let ow = w.div_ceil(S);
    let full_w = w / S;
    // A block clipped by the frame's edge, scaled to a full block's sum.
    let clipped = |by: usize, bx: usize| {
        let ys = by * S..((by + 1) * S).min(h);
        let xs = bx * S..((bx + 1) * S).min(w);
        let mut sum = 0u32;
        for y in ys.clone() {
            let line = px
                .get(3 * (y * w + xs.start)..3 * (y * w + xs.end))
                .unwrap_or(&[]);
            for p in line.chunks_exact(3) {
                sum += u32::from(p[0]) + 2 * u32::from(p[1]) + u32::from(p[2]);
            }
        }
        let n = ((ys.len() * xs.len()) as u32).max(1);
        ((sum * (S * S) as u32 + n / 2) / n) as u16
    };
    out.par_chunks_mut(ow).enumerate().for_each(|(by, row)| {
        if (by + 1) * S > h {
            row.iter_mut()
                .enumerate()
                .for_each(|(bx, o)| *o = clipped(by, bx));
            return;
        }
        let (full, partial) = row.split_at_mut(full_w.min(row.len()));
        full.fill(0);
        for y in by * S..(by + 1) * S {
            let line = px.get(3 * y * w..3 * (y * w + S * full_w)).unwrap_or(&[]);
            for (o, block) in full.iter_mut().zip(line.chunks_exact(3 * S)) {
                let mut sum = 0u16;
                for p in block.chunks_exact(3) {
                    sum += u16::from(p[0]) + 2 * u16::from(p[1]) + u16::from(p[2]);
                }
                *o += sum;
            }
        }
        for (k, o) in partial.iter_mut().enumerate() {
            *o = clipped(by, full_w + k);
        }
    });
}

/// `out[by, bx] = sum over the s x s block of R + 2G + B`, blocks clipped at the edges and
/// scaled to a full block's sum.
fn block_luma<P: Pixel, T: Copy + Send>(
    a: &ArrayView3<'_, P>,
    s: usize,
    mut out: ndarray::ArrayViewMut2<'_, T>,
    cast: impl Fn(f32) -> T + Sync,
) -> Result<()> {
    let (h, w, _) = a.dim();
    let ow = out.dim().1;
    let Some(out) = out.as_slice_mut() else {
        return Err(Error::Config("internal: luminance buffer layout".into()));
    };
    let rows = contiguous(a);
    let full = (s * s) as f32;
    out.par_chunks_mut(ow).enumerate().for_each(|(by, row)| {
        let ys = by * s..((by + 1) * s).min(h);
        for (bx, o) in row.iter_mut().enumerate() {
            let xs = bx * s..((bx + 1) * s).min(w);
            let mut sum = 0.0f32;
            for y in ys.clone() {
                for x in xs.clone() {
                    let [r, g, b] = rows.at(y, x);
                    sum += r + 2.0 * g + b;
                }
            }
            let n = (ys.len() * xs.len()) as f32;
            *o = cast((sum * full / n).round_ties_even());
        }
    });
    Ok(())
}

fn copy_background<P: Pixel>(a: &ArrayView3<'_, P>, bg: &mut [[f32; 3]]) {
    let w = a.dim().1;
    let rows = contiguous(a);
    bg.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, b) in row.iter_mut().enumerate() {
            *b = rows.at(y, x);
        }
    });
}

/// The backgrounds' update after a fused frame, on the rows of this `phase` (one row in
/// [`BACKGROUND_ROWS`] per frame, at that many times the rate): pixels outside `moving` move
/// towards the frame, and those not yet `known` take it. The IR model, when given, is
/// updated first, from the pixels known before this frame.
fn update_backgrounds<P: Pixel>(
    a: &ArrayView3<'_, P>,
    ir: Option<(FrameView<'_>, &mut [f32])>,
    moving: &[bool],
    (rate, test): (f32, ObjectTest),
    phase: usize,
    (bg, known): (&mut [[f32; 3]], &mut [bool]),
) {
    let w = a.dim().1;
    let rows = contiguous(a);
    let rate = (rate * BACKGROUND_ROWS as f32).min(1.0);
    let ghost_rate = GHOST_RATE.max(rate);
    let colour_row = |y: usize, row: &mut [[f32; 3]], known: &mut [bool], moving: &[bool]| {
        let pixels = row.iter_mut().zip(known.iter_mut()).zip(moving);
        for (x, ((b, k), &m)) in pixels.enumerate() {
            // Moving pixels keep their model; pixels first seen still take the frame; still
            // pixels that show an object where none moves (a ghost of one that stood there in
            // the first frames, or one that stopped) are learnt fast.
            let now = rows.at(y, x);
            let r = if m {
                0.0
            } else if !*k {
                1.0
            } else if test.differs(now, *b) {
                ghost_rate
            } else {
                rate
            };
            *k |= !m;
            for (v, n) in b.iter_mut().zip(now) {
                *v += r * (n - *v);
            }
        }
    };
    let colour = bg.par_chunks_mut(w).zip(known.par_chunks_mut(w));
    let colour = colour.zip(moving.par_chunks(w)).enumerate();
    match ir {
        Some((frame, ir_bg)) => colour
            .zip(ir_bg.par_chunks_mut(w))
            .skip(phase)
            .step_by(BACKGROUND_ROWS)
            .for_each(|((y, ((row, known), moving)), ir_row)| {
                dispatch!(&frame, f => {
                    let line = f.row(y);
                    let pixels = ir_row.iter_mut().zip(&*known).zip(moving).zip(line.iter());
                    for (((b, &k), &m), &v) in pixels {
                        let r = if m {
                            0.0
                        } else if !k {
                            1.0
                        } else {
                            rate
                        };
                        *b += r * (v.to_f32() - *b);
                    }
                });
                colour_row(y, row, known, moving);
            }),
        None => colour
            .skip(phase)
            .step_by(BACKGROUND_ROWS)
            .for_each(|(y, ((row, known), moving))| colour_row(y, row, known, moving)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_noise::Gauss;
    use ndarray::Array3;

    #[test]
    fn the_ground_spread_is_the_noise_sigma_and_leaves_light_and_objects_out() {
        let (h, w) = (64, 96);
        // The IR's noise has its own generator, so the colour's is the same draw as it is
        // without IR.
        let (mut g, mut g_ir) = (Gauss(7), Gauss(8));
        let bg = vec![[100.0f32, 110.0, 120.0]; h * w];
        let ir_bg = vec![50.0f32; h * w];
        let noisy = |g: &mut Gauss, b: [f32; 3]| b.map(|v| v + 3.0 * g.next() as f32);
        let mut frame = Array3::<f32>::zeros((h, w, 3));
        let mut ir = Array2::<f32>::zeros((h, w));
        let mut moving = vec![false; h * w];
        for y in 0..h {
            for x in 0..w {
                let mut v = noisy(&mut g, bg[y * w + x]);
                let mut t = ir_bg[y * w + x] + 2.0 * g_ir.next() as f32;
                // A cloud's shadow over two fifths of the ground, which the background has
                // not followed yet, and a warm object over another fifth.
                if x < 2 * w / 5 {
                    v = v.map(|c| 0.55 * c);
                } else if x < 3 * w / 5 {
                    v = [250.0, 20.0, 30.0];
                    t += 40.0;
                    moving[y * w + x] = true;
                }
                for c in 0..3 {
                    frame[(y, x, c)] = v[c];
                }
                ir[(y, x)] = t;
            }
        }
        let known = vec![true; h * w];
        let none = vec![false; h * w];
        let mut samples = (Vec::new(), Vec::new());
        let with_ir = Some((FrameView::F32(ir.view()), &ir_bg[..]));
        for phase in 0..BACKGROUND_ROWS {
            let ground = (&bg[..], &known[..]);
            let still = (&moving[..], &none[..]);
            let watched = (None, None, None);
            let (colour, ir) = ground_spread(
                &frame.view(),
                with_ir,
                ground,
                still,
                watched,
                phase,
                &mut samples,
            );
            assert!(
                colour.is_some_and(|s| (s / 3.0 - 1.0).abs() < 0.15),
                "{colour:?}"
            );
            assert!(ir.is_some_and(|s| (s / 2.0 - 1.0).abs() < 0.15), "{ir:?}");
        }
        let unknown = vec![false; h * w];
        let frame_as_bg: Vec<f32> = ir.iter().copied().collect();
        let flat = Some((FrameView::F32(ir.view()), &frame_as_bg[..]));
        let mut spread_of = |ir, known: &[bool], tightened: &[bool]| {
            let (ground, still) = ((&bg[..], known), (&moving[..], tightened));
            let watched = (None, None, None);
            ground_spread(&frame.view(), ir, ground, still, watched, 0, &mut samples)
        };
        // Without the IR frame, its spread is not known; nothing known yet: neither is.
        let spread = spread_of(None, &known, &none);
        assert!(spread.0.is_some() && spread.1.is_none());
        assert_eq!(spread_of(with_ir, &unknown, &none), (None, None));
        // Still ground's IR that has not changed at all (the IR background just taken from
        // the frame) says nothing of its noise.
        let spread = spread_of(flat, &known, &none);
        assert!(spread.0.is_some() && spread.1.is_none());
        // What the tightening removed is not sampled.
        assert_eq!(spread_of(with_ir, &known, &known), (None, None));
        // A region of interest of a fiftieth of the frame still gets its estimate.
        let roi: Vec<bool> = (0..h * w).map(|i| i % w >= w - 10 && i / w < 12).collect();
        let n = roi.iter().filter(|&&v| v).count();
        let ground = (&bg[..], &known[..]);
        let still = (&moving[..], &none[..]);
        let (small, _) = ground_spread(
            &frame.view(),
            with_ir,
            ground,
            still,
            (Some(&roi), None, Some(n)),
            0,
            &mut samples,
        );
        assert!(
            small.is_some_and(|s| (s / 3.0 - 1.0).abs() < 0.3),
            "{small:?}"
        );
        // The tightening takes the colour's spread only where it is well beyond the noise.
        assert_eq!(ground_noise(2.0, Some(3.0)), 2.0);
        assert_eq!(ground_noise(2.0, Some(5.0)), 5.0);
        assert_eq!(ground_noise(2.0, None), 2.0);
    }

    #[test]
    fn light_changes_are_recognised() {
        let t = LightTest::new(&MotionConfig::default(), 0.0);
        let bg = [120.0, 130.0, 140.0];
        // A bluish cast shadow, a cloud, the sun coming back.
        assert!(t.is_light([66.0, 75.0, 92.0], bg));
        assert!(t.is_light([84.0, 91.0, 98.0], bg));
        assert!(t.is_light([150.0, 163.0, 175.0], bg));
        // A red coat, a dark-green one, a white shirt over grey.
        assert!(!t.is_light([200.0, 40.0, 40.0], bg));
        assert!(!t.is_light([30.0, 80.0, 35.0], bg));
        assert!(!t.is_light([250.0, 250.0, 250.0], [60.0, 120.0, 200.0]));
    }

    #[test]
    fn a_colour_that_brightens_one_channel_and_darkens_another_is_not_light() {
        let t = LightTest::new(&MotionConfig::default(), 0.5);
        // A face over a light pavement as a 4:2:0 video decodes it: the blurred chroma
        // leaves the channels' ratios within the spread of light, but red rises as blue
        // falls.
        let pavement = [172.0, 166.0, 160.0];
        assert!(!t.is_light([186.0, 162.0, 139.0], pavement));
        // A camera's white balance drifting by 2 % is still light; so is a warm sunlit
        // patch brightening red more than blue.
        assert!(t.is_light([175.0, 166.0, 157.0], pavement));
        assert!(t.is_light([230.0, 210.0, 190.0], pavement));
    }

    #[test]
    fn dark_channels_are_judged_within_their_noise() {
        // A shadow keeping 45 % of red, 60 % of blue, on grass whose red is dark: with
        // noise, the red ratio is uncertain enough for the spread to be that of light.
        let bg = [30.0, 110.0, 60.0];
        let shadow = [12.0, 58.0, 37.0];
        let quiet = LightTest::new(&MotionConfig::default(), 0.0);
        let noisy = LightTest::new(&MotionConfig::default(), 1.5);
        assert!(!quiet.is_light(shadow, bg));
        assert!(noisy.is_light(shadow, bg));
        // Noise does not make an object's colour light.
        assert!(!noisy.is_light([200.0, 40.0, 40.0], [120.0, 130.0, 140.0]));
        assert!(!noisy.is_light([30.0, 80.0, 35.0], [120.0, 130.0, 140.0]));
    }

    #[test]
    fn integer_luminance_is_the_general_one_at_every_block_size() {
        for (h, w) in [(9, 13), (8, 12), (1, 5), (7, 1)] {
            let frame = ndarray::Array3::from_shape_fn((h, w, 3), |(y, x, c)| {
                ((y * 37 + x * 11 + c * 101) * 7 % 256) as u8
            });
            for s in 1..=4 {
                let dim = (h.div_ceil(s), w.div_ceil(s));
                let mut general = Array2::<u16>::zeros(dim);
                let view = frame.view();
                assert!(block_luma(&view, s, general.view_mut(), |v| v as u16).is_ok());
                let mut fast = vec![0u16; dim.0 * dim.1];
                block_luma_u8(frame.as_slice().unwrap_or(&[]), h, w, s, &mut fast);
                assert_eq!(
                    general.as_slice(),
                    Some(&fast[..]),
                    "{h}x{w}, blocks of {s}"
                );
            }
        }
    }

    #[test]
    fn motion_sources_parse_by_name() {
        for (name, want) in [
            ("ir", MotionSource::Ir),
            ("RGB", MotionSource::Rgb),
            ("fused", MotionSource::Fused),
        ] {
            assert_eq!(name.parse::<MotionSource>().ok(), Some(want));
        }
        let err = "both".parse::<MotionSource>().err().map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("ir, rgb, fused")));
    }

    #[test]
    fn config_is_validated() {
        for bad in [
            MotionConfig {
                rgb_scale: 0,
                ..Default::default()
            },
            MotionConfig {
                light_min_ratio: f32::NAN,
                ..Default::default()
            },
            MotionConfig {
                background_rate: 0.0,
                ..Default::default()
            },
        ] {
            assert!(matches!(bad.validate(), Err(Error::Config(_))));
        }
        assert!(MotionConfig::default().validate().is_ok());
    }
}
