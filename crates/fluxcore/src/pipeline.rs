//! The whole system, streaming (Fig. 1 of the paper; docs/design.md): flux tensor motion
//! detection on IR, fused-edge segmentation of the motion blobs on IR + RGB, tracking.
//!
//! The motion result for frame `t` exists once frame `t + latency` has arrived, so
//! [`Pipeline`] keeps the raw frames it still needs in a ring of `latency + 1` frames and
//! runs the later stages on frame `t` then. Every input frame gets exactly one result, in
//! order; [`Pipeline::finish`] returns the tail with the trajectories and events. With
//! bounded history ([`Pipeline::with_keep_history`]) each result also carries the
//! trajectories and events that became final, and memory stays constant.

use std::time::{Duration, Instant};

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

use crate::dispatch;
use crate::edges::check_inputs;
use crate::error::{Error, Result};
use crate::flux::{FluxConfig, FluxFrameRef, FluxTensor, ObjectCells};
use crate::frame::{ColorView, FrameView, OwnedColor, OwnedFrame};
use crate::morphology::MorphScratch;
use crate::motion::{self, ColorHold, ColorMotion, IrFrame, MotionConfig, MotionSource};
use crate::register::{self, Homography};
use crate::scale::{scaled_area, ObjectScale};
use crate::segment::{
    SegmentConfig, SegmentStats, Segmenter, StreamInputs, WarmStart, WARM_MIN_AGE,
};
use crate::track::{ObjectTracker, TrackConfig, TrackedObject, TrackingSummary};

/// A named starting point for a [`PipelineConfig`].
///
/// ```rust
/// use fluxcore::{PipelineConfig, Preset};
/// use fluxcore::flux::Threshold;
///
/// assert_eq!("paper".parse::<Preset>()?, Preset::Paper);
/// let paper = PipelineConfig::preset(Preset::Paper);
/// assert_eq!(paper.flux.threshold, Threshold::Fixed(4.0));
/// assert_eq!(PipelineConfig::default().flux.threshold, Threshold::Auto);
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The recommended settings: the paper's system with the automatic threshold and the
    /// extensions that make it work on other sensors.
    #[default]
    Default,
    /// Exactly the paper's system (IR-only motion, `T = 4`), so that its experiments stay
    /// reproducible.
    Paper,
}

impl Preset {
    /// The presets' names, as configs and the command line spell them.
    pub const NAMES: [&'static str; 2] = ["default", "paper"];
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Preset::Default => "default",
            Preset::Paper => "paper",
        })
    }
}

impl std::str::FromStr for Preset {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s.trim().to_ascii_lowercase().as_str() {
            "default" => Ok(Preset::Default),
            "paper" => Ok(Preset::Paper),
            _ => Err(Error::Config(format!(
                "preset must be one of {}, got {s:?}",
                Preset::NAMES.join(", ")
            ))),
        }
    }
}

/// The configuration of every stage; a TOML file with `[flux]`, `[motion]`, `[segment.edges]`,
/// `[segment.contour]`, `[segment.split]`, `[segment.stage]` and `[track]` tables maps onto
/// it. A top-level `preset = "paper"` starts from [`Preset::Paper`]; missing keys keep the
/// preset's values, unknown keys are an error.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// How large objects are relative to the defaults' 320x240 ([`ObjectScale`]; TOML
    /// `object_scale = "auto"` or a number): the object-sized values (least areas, the edges'
    /// smoothing) are given at that reference and follow the objects' size
    /// ([`for_object_scale`](Self::for_object_scale)). `Auto` (the default) takes it from the
    /// first frame's size; the paper preset keeps 1.
    pub object_scale: ObjectScale,
    /// Motion detection (Section II).
    pub flux: FluxConfig,
    /// Which sensors motion comes from, and the visible detector's options.
    pub motion: MotionConfig,
    /// Segmentation (Sections III–V).
    pub segment: SegmentConfig,
    /// Tracking (Section VI).
    pub track: TrackConfig,
    /// The homography from RGB to IR pixel coordinates ([`Homography`]; TOML
    /// `homography = [[a, b, c], [d, e, f], [g, h, i]]`) when the colour frames are not
    /// registered with the IR frames: each is then warped onto the IR grid before motion
    /// fusion and the edges ([`crate::register`]), and may have another size. `None`: the
    /// colour frames are registered already (same size).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub homography: Option<Homography>,
}

impl PipelineConfig {
    /// The configuration of a preset.
    pub fn preset(preset: Preset) -> Self {
        match preset {
            Preset::Default => PipelineConfig::default(),
            Preset::Paper => PipelineConfig {
                object_scale: ObjectScale::Fixed(1.0),
                flux: FluxConfig::paper(),
                motion: MotionConfig::paper(),
                segment: SegmentConfig::paper(),
                track: TrackConfig::paper(),
                homography: None,
            },
        }
    }

    /// These settings, given for 30 fps, for a video of `fps` frames per second: the
    /// tracker's time-like values through [`TrackConfig::for_frame_rate`] and the visible
    /// detector's background rate with the same time constant. The flux tensor's filters
    /// are kept: they are derivatives over consecutive frames, whose lengths set the
    /// detector's noise suppression rather than a duration. Unchanged at 30 fps.
    pub fn for_frame_rate(&self, fps: f64) -> Self {
        let k = fps / TrackConfig::REFERENCE_FPS;
        if k == 1.0 || !k.is_finite() || k <= 0.0 {
            return self.clone();
        }
        let mut cfg = self.clone();
        cfg.track = self.track.for_frame_rate(fps);
        cfg.motion.background_rate =
            crate::track::rate_for_frame_rate(self.motion.background_rate, k);
        cfg
    }

    /// These settings, given at the defaults' reference scale (320x240), for objects `s`
    /// times as large (see [`crate::scale`]): the least areas of a motion blob
    /// (`flux.min_area`), of a segmented region (`segment.stage.min_area`), of a shape
    /// split's part (`segment.split.min_part_area`) and of a track (`track.min_mean_area`)
    /// times `s^2`, the edge indicators' smoothing `segment.edges.sigma` times `min(s, 1)`.
    /// Unchanged at 1.
    ///
    /// ```rust
    /// use fluxcore::PipelineConfig;
    ///
    /// let d = PipelineConfig::default();
    /// let half = d.for_object_scale(0.5);
    /// assert_eq!(half.segment.stage.min_area * 4, d.segment.stage.min_area);
    /// assert_eq!(half.segment.edges.sigma * 2.0, d.segment.edges.sigma);
    /// let double = d.for_object_scale(2.0);
    /// assert_eq!(double.track.min_mean_area, 4.0 * d.track.min_mean_area);
    /// assert_eq!(double.segment.edges.sigma, d.segment.edges.sigma);
    /// assert_eq!(d.for_object_scale(1.0), d);
    /// ```
    pub fn for_object_scale(&self, s: f64) -> Self {
        if s == 1.0 || !s.is_finite() || s <= 0.0 {
            return self.clone();
        }
        let mut cfg = self.clone();
        cfg.flux.min_area = scaled_area(self.flux.min_area, s);
        cfg.segment.stage.min_area = scaled_area(self.segment.stage.min_area, s);
        cfg.segment.split.min_part_area = scaled_area(self.segment.split.min_part_area, s);
        cfg.track.min_mean_area = (f64::from(self.track.min_mean_area) * s * s) as f32;
        cfg.segment.edges.sigma = self.segment.edges.sigma * s.min(1.0) as f32;
        cfg
    }

    /// Checks every stage's values.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        self.object_scale.validate()?;
        self.flux.validate()?;
        self.motion.validate()?;
        self.segment.validate()?;
        self.track.validate()
    }

    /// Parses and validates a TOML document, starting from its `preset` (or `base`, when
    /// the document names none).
    ///
    /// # Errors
    /// [`Error::Config`] with the parser's message (line, unknown key, wrong type).
    pub fn from_toml_str_with(text: &str, base: Preset) -> Result<Self> {
        let mut table: toml::Table =
            toml::from_str(text).map_err(|e| Error::Config(format!("TOML: {e}")))?;
        let preset = match table.remove("preset") {
            Some(toml::Value::String(name)) => name.parse()?,
            Some(other) => {
                return Err(Error::Config(format!(
                    "preset must be one of {}, got {other}",
                    Preset::NAMES.join(", ")
                )))
            }
            None => base,
        };
        let cfg = PipelineConfig::preset(preset).overlaid(table)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// [`from_toml_str_with`](Self::from_toml_str_with) starting from [`Preset::Default`].
    ///
    /// # Errors
    /// [`Error::Config`] with the parser's message (line, unknown key, wrong type).
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::from_toml_str_with(text, Preset::Default)
    }

    /// This configuration with the keys of `table` (same layout as the TOML file) replaced.
    ///
    /// # Errors
    /// [`Error::Config`] naming an unknown key or a value of the wrong type.
    pub fn overlaid(&self, table: toml::Table) -> Result<Self> {
        let mut base =
            toml::Table::try_from(self).map_err(|e| Error::Config(format!("TOML: {e}")))?;
        merge_tables(&mut base, table);
        toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| Error::Config(format!("TOML: {e}")))
    }

    /// The configuration as a TOML document.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// Replaces the values of `base` by those of `over`, table by table.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Time spent in each stage.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Motion detection.
    pub motion: Duration,
    /// Segmentation.
    pub segment: Duration,
    /// Tracking.
    pub track: Duration,
}

/// What the motion detector used for one frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotionStats {
    /// The threshold `T` of the motion mask (input units squared).
    pub threshold: f32,
    /// The sensor's noise as the detector sees it (input units; [`FluxFrame::noise_sigma`]).
    ///
    /// [`FluxFrame::noise_sigma`]: crate::FluxFrame::noise_sigma
    pub noise_sigma: f32,
}

impl MotionStats {
    fn of(r: &FluxFrameRef<'_>) -> Self {
        MotionStats {
            threshold: r.threshold,
            noise_sigma: r.noise_sigma,
        }
    }
}

/// One frame's result, borrowed from the pipeline (valid until the next call).
#[derive(Debug, Clone, Copy)]
pub struct FrameOutput<'a> {
    /// Index of the frame it describes.
    pub index: u64,
    /// Motion mask `FGM`.
    pub motion: ArrayView2<'a, bool>,
    /// Refined regions `FGR` (labels of the segmentation, 0 background).
    pub regions: ArrayView2<'a, u32>,
    /// Object ids per pixel (0 background).
    pub ids: ArrayView2<'a, u32>,
    /// The objects seen in the frame.
    pub objects: &'a [TrackedObject],
    /// Segmentation counters.
    pub segment_stats: SegmentStats,
    /// The motion detector's threshold and noise estimate for the frame.
    pub motion_stats: MotionStats,
    /// With bounded history, the trajectories, events and pruned ids that became final
    /// with this frame ([`ObjectTracker::ended`]); empty when the history is kept.
    pub ended: &'a TrackingSummary,
}

/// One frame's result, owned.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedFrameOutput {
    /// Index of the frame it describes.
    pub index: u64,
    /// Motion mask `FGM`.
    pub motion: Array2<bool>,
    /// Refined regions `FGR`.
    pub regions: Array2<u32>,
    /// Object ids per pixel.
    pub ids: Array2<u32>,
    /// The objects seen in the frame.
    pub objects: Vec<TrackedObject>,
    /// Segmentation counters.
    pub segment_stats: SegmentStats,
    /// The motion detector's threshold and noise estimate for the frame.
    pub motion_stats: MotionStats,
    /// With bounded history, what became final with this frame (see [`FrameOutput::ended`]).
    pub ended: TrackingSummary,
}

impl OwnedFrameOutput {
    /// The result as the borrowed form that [`Pipeline::update`] returns.
    pub fn view(&self) -> FrameOutput<'_> {
        FrameOutput {
            index: self.index,
            motion: self.motion.view(),
            regions: self.regions.view(),
            ids: self.ids.view(),
            objects: &self.objects,
            segment_stats: self.segment_stats,
            motion_stats: self.motion_stats,
            ended: &self.ended,
        }
    }
}

impl FrameOutput<'_> {
    /// Copies the result into owned arrays.
    pub fn to_owned(&self) -> OwnedFrameOutput {
        OwnedFrameOutput {
            index: self.index,
            motion: self.motion.to_owned(),
            regions: self.regions.to_owned(),
            ids: self.ids.to_owned(),
            objects: self.objects.to_vec(),
            segment_stats: self.segment_stats,
            motion_stats: self.motion_stats,
            ended: self.ended.clone(),
        }
    }
}

/// Segmentation and tracking of one frame whose motion mask is known.
struct Back<'a> {
    segmenter: &'a mut Segmenter,
    tracker: &'a mut ObjectTracker,
    regions: &'a mut Array2<u32>,
    times: &'a mut StageTimes,
    /// The tracked objects' predictions for the next frame's contours.
    warm: &'a mut WarmStart,
    /// The ids of the tracks standing still (a buffer for the IR hold).
    standing: &'a mut Vec<u32>,
}

impl<'a> Back<'a> {
    /// [`run`](Back::run) with the segmenter told the frame's noise, and the frame's result,
    /// borrowed from the regions and the tracker (both [`Pipeline::update`] and
    /// [`Pipeline::finish`], which copies it out).
    fn output<'m>(
        mut self,
        index: u64,
        mask: ArrayView2<'m, bool>,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        hold: Option<ColorHold<'_>>,
        motion_stats: MotionStats,
    ) -> Result<FrameOutput<'m>>
    where
        'a: 'm,
    {
        self.segmenter.set_ir_noise(motion_stats.noise_sigma);
        let segment_stats = self.run(index, mask, ir, rgb, hold)?;
        let (regions, tracker): (&'a Array2<u32>, &'a ObjectTracker) = (self.regions, self.tracker);
        Ok(FrameOutput {
            index,
            motion: mask,
            regions: regions.view(),
            ids: tracker.id_labels(),
            objects: tracker.objects(),
            segment_stats,
            motion_stats,
            ended: tracker.ended(),
        })
    }

    /// The same stages, borrowed again (for one frame of [`Pipeline::finish`]).
    fn reborrow(&mut self) -> Back<'_> {
        Back {
            segmenter: self.segmenter,
            tracker: self.tracker,
            regions: self.regions,
            times: self.times,
            warm: self.warm,
            standing: self.standing,
        }
    }

    fn run(
        &mut self,
        index: u64,
        mask: ArrayView2<'_, bool>,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        hold: Option<ColorHold<'_>>,
    ) -> Result<SegmentStats> {
        if self.regions.dim() != ir.dim() {
            *self.regions = Array2::zeros(ir.dim());
        }
        let t0 = Instant::now();
        // The inputs were checked once, at `Pipeline::update`.
        let ir_hold = self.tracker.ir_background(self.standing);
        let stream = StreamInputs {
            hold,
            warm: Some(self.warm),
            ir_hold,
        };
        let stats = self
            .segmenter
            .segment_into_unchecked(ir, rgb, mask, self.regions, stream)?;
        let t1 = Instant::now();
        let edges = self.segmenter.fused_edges(ir, rgb);
        self.tracker
            .update_unchecked(index, self.regions.view(), edges)?;
        let t2 = Instant::now();
        let stage = &self.segmenter.config().stage;
        if stage.warm_start && stage.active_contours {
            let (h, w) = ir.dim();
            self.warm.clear(h, w);
            for (mask, shift, sure) in self.tracker.predictions(WARM_MIN_AGE) {
                self.warm.add(mask, shift, sure, stage)?;
            }
        }
        self.times.segment += (t1 - t0) + t2.elapsed();
        self.times.track += t2 - t1;
        Ok(stats)
    }
}

/// The IR and colour frames of result `index`, from the rings [`Pipeline::update`] stores
/// them in.
fn ring_frames<'r>(
    ring_ir: &'r [Option<OwnedFrame>],
    ring_rgb: &'r [Option<OwnedColor>],
    index: u64,
) -> Result<(FrameView<'r>, Option<ColorView<'r>>)> {
    let slot = (index % ring_ir.len() as u64) as usize;
    let Some(ir) = ring_ir.get(slot).and_then(Option::as_ref) else {
        return Err(Error::Config(
            "internal: frame missing from the ring".into(),
        ));
    };
    let rgb = ring_rgb
        .get(slot)
        .and_then(Option::as_ref)
        .map(OwnedColor::view);
    Ok((ir.view(), rgb))
}

/// The streaming tracker: IR (and optionally RGB) frames in, tracked objects out.
///
/// ```rust
/// use fluxcore::{FrameView, Pipeline, PipelineConfig};
/// use ndarray::{s, Array2};
///
/// let mut pipeline = Pipeline::new(PipelineConfig::default())?;
/// let mut results = 0;
/// for t in 0..40 {
///     // A warm 12x12 square moving right over a cool background.
///     let mut ir = Array2::<u8>::from_elem((60, 100), 40);
///     let x = 5 + 2 * t;
///     ir.slice_mut(s![24..36, x..x + 12]).fill(200);
///     if let Some(out) = pipeline.update(FrameView::U8(ir.view()), None)? {
///         assert_eq!(out.index, results);
///         results += 1;
///     }
/// }
/// // The frames still in flight, then the trajectories.
/// let (tail, summary) = pipeline.finish()?;
/// assert_eq!(results as usize + tail.len(), 40);
/// assert_eq!(summary.trajectories.len(), 1);
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Pipeline {
    cfg: PipelineConfig,
    flux: FluxTensor,
    /// The visible detector, unless motion comes from IR alone.
    color: Option<ColorMotion>,
    segmenter: Segmenter,
    tracker: ObjectTracker,
    ring_ir: Vec<Option<OwnedFrame>>,
    ring_rgb: Vec<Option<OwnedColor>>,
    with_rgb: Option<bool>,
    frames_in: u64,
    regions: Array2<u32>,
    times: StageTimes,
    /// The next frame's warm start of the contours.
    warm: WarmStart,
    /// The ids of the tracks standing still, for the IR hold (kept from frame to frame).
    standing: Vec<u32>,
    /// Where the IR detector's own last mask has objects (IR alone), and the buffers that
    /// mark them.
    ir_objects: ObjectCells,
    object_scratch: (Vec<u8>, MorphScratch),
    /// The region of interest ([`Pipeline::set_roi`]).
    roi: Option<Array2<bool>>,
    /// The (colour, IR) frame sizes the coverage of the warped colour frames was computed
    /// for.
    coverage_for: Option<((usize, usize), (usize, usize))>,
    /// The object scale the stages were built for.
    built_scale: f64,
    /// The object scale of this stream, once known.
    scale: Option<f64>,
}

/// The stages of `cfg` (already scaled), from scratch.
fn build_stages(
    cfg: &PipelineConfig,
) -> Result<(FluxTensor, Option<ColorMotion>, Segmenter, ObjectTracker)> {
    Ok((
        FluxTensor::new(cfg.flux.clone())?,
        match cfg.motion.source {
            MotionSource::Ir => None,
            _ => Some(ColorMotion::new(cfg.motion, &cfg.flux)?),
        },
        Segmenter::new(cfg.segment)?,
        ObjectTracker::new(cfg.track)?,
    ))
}

impl Pipeline {
    /// Validates `cfg` and builds every stage.
    ///
    /// # Errors
    /// [`Error::Config`] when a value is out of range.
    pub fn new(cfg: PipelineConfig) -> Result<Self> {
        cfg.validate()?;
        let ring = cfg.flux.latency() + 1;
        // With `Auto` the scale is known at the first frame; the stages start at 1.
        let (built_scale, scale) = match cfg.object_scale {
            ObjectScale::Fixed(s) => (s, Some(s)),
            ObjectScale::Auto => (1.0, None),
        };
        let (flux, color, segmenter, tracker) = build_stages(&cfg.for_object_scale(built_scale))?;
        Ok(Pipeline {
            flux,
            color,
            segmenter,
            tracker,
            ring_ir: vec![None; ring],
            ring_rgb: vec![None; ring],
            with_rgb: None,
            frames_in: 0,
            regions: Array2::zeros((0, 0)),
            times: StageTimes::default(),
            warm: WarmStart::default(),
            standing: Vec::new(),
            ir_objects: ObjectCells::default(),
            object_scratch: (Vec::new(), MorphScratch::default()),
            roi: None,
            coverage_for: None,
            built_scale,
            scale,
            cfg,
        })
    }

    /// Builds the stages again for the object scale of frames of `dim` when it differs from
    /// the one they have (the first frame of a stream with [`ObjectScale::Auto`]).
    fn fit_scale(&mut self, dim: (usize, usize)) -> Result<()> {
        let s = self.cfg.object_scale.resolve(dim);
        if s != self.built_scale {
            // A value valid at the reference may leave its range once scaled; the stages
            // check their settings as they are built.
            let (mut flux, mut color, segmenter, tracker) =
                build_stages(&self.cfg.for_object_scale(s)).map_err(|e| match e {
                    Error::Config(m) => Error::Config(format!(
                        "{m} (after object_scale {s:.2} for {}x{} frames scaled it; give a \
                         fixed object_scale or a smaller value)",
                        dim.1, dim.0
                    )),
                    other => other,
                })?;
            if let Some(roi) = &self.roi {
                flux.set_roi(Some(roi.view()))?;
                if let Some(c) = &mut color {
                    c.set_roi(Some(roi.view()))?;
                }
            }
            let keep = self.tracker.keeps_history();
            (self.flux, self.color, self.segmenter) = (flux, color, segmenter);
            self.tracker = tracker.with_keep_history(keep);
            self.coverage_for = None;
            self.built_scale = s;
        }
        self.scale = Some(s);
        Ok(())
    }

    /// The object scale the stream is processed at ([`PipelineConfig::object_scale`]):
    /// `None` with `Auto` until the first frame of a stream has come.
    pub fn object_scale(&self) -> Option<f64> {
        self.scale
    }

    /// Watches only the pixels where `roi` is true (`H x W`, the IR frames' size; CDnet's
    /// `ROI.bmp` with nonzero = watched), or every pixel with `None`; starts a new stream.
    ///
    /// Nothing outside the region becomes motion or an object, and what moves outside does
    /// not change the motion inside: both detectors see the pixels outside frozen at the
    /// stream's first frame, so their spatial windows carry no change across the border
    /// ([`FluxTensor::set_roi`]), and the motion mask is false outside.
    ///
    /// ```rust
    /// use fluxcore::{FrameView, Pipeline, PipelineConfig};
    /// use ndarray::{s, Array2};
    ///
    /// // Watch the left half; one square crosses it, another moves in the right half.
    /// let roi = Array2::from_shape_fn((60, 120), |(_, x)| x < 60);
    /// let mut pipeline = Pipeline::new(PipelineConfig::default())?.with_roi(roi.view())?;
    /// for t in 0..40 {
    ///     let mut ir = Array2::<u8>::from_elem((60, 120), 40);
    ///     ir.slice_mut(s![10..22, 2 + t..14 + t]).fill(200);
    ///     ir.slice_mut(s![36..48, 64 + t..76 + t]).fill(200);
    ///     pipeline.update(FrameView::U8(ir.view()), None)?;
    /// }
    /// let (_tail, summary) = pipeline.finish()?;
    /// assert_eq!(summary.trajectories.len(), 1);
    /// // A mask of another size than the frames.
    /// let wrong = Array2::from_elem((10, 10), true);
    /// let mut p = Pipeline::new(PipelineConfig::default())?.with_roi(wrong.view())?;
    /// let ir = Array2::<u8>::zeros((60, 120));
    /// let err = p.update(FrameView::U8(ir.view()), None).err();
    /// assert!(matches!(err, Some(fluxcore::Error::RoiSize { .. })));
    /// # Ok::<(), fluxcore::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::EmptyRoi`] when `roi` watches no pixel; a mask of another size than the IR
    /// frames is [`Error::RoiSize`] at [`update`](Pipeline::update).
    ///
    /// [`FluxTensor::set_roi`]: crate::FluxTensor::set_roi
    pub fn set_roi(&mut self, roi: Option<ArrayView2<'_, bool>>) -> Result<()> {
        self.flux.set_roi(roi)?;
        if let Some(c) = &mut self.color {
            c.set_roi(roi)?;
        }
        self.roi = roi.map(|r| r.to_owned());
        self.reset();
        Ok(())
    }

    /// The pipeline watching only `roi` ([`set_roi`](Pipeline::set_roi)).
    ///
    /// # Errors
    /// As [`set_roi`](Pipeline::set_roi).
    pub fn with_roi(mut self, roi: ArrayView2<'_, bool>) -> Result<Self> {
        self.set_roi(Some(roi))?;
        Ok(self)
    }

    /// The region of interest, if one is set.
    pub fn roi(&self) -> Option<ArrayView2<'_, bool>> {
        self.roi.as_ref().map(Array2::view)
    }

    /// The pipeline with its tracker's history kept (`true`, the default) or bounded
    /// (`false`, for endless streams); see [`ObjectTracker::with_keep_history`]. With
    /// bounded history every [`FrameOutput::ended`] carries what became final, and
    /// [`finish`](Self::finish) returns only what was still open; memory stays constant
    /// however long the stream runs.
    ///
    /// ```rust
    /// use fluxcore::{FrameView, Pipeline, PipelineConfig};
    /// use ndarray::{s, Array2};
    ///
    /// let mut pipeline = Pipeline::new(PipelineConfig::default())?.with_keep_history(false);
    /// let mut ended = Vec::new();
    /// for t in 0..400 {
    ///     // A warm square crossing in frames 0..40, then an empty scene.
    ///     let mut ir = Array2::<u8>::from_elem((60, 100), 40);
    ///     if t < 40 {
    ///         let x = 5 + 2 * t;
    ///         ir.slice_mut(s![24..36, x..x + 12]).fill(200);
    ///     }
    ///     if let Some(out) = pipeline.update(FrameView::U8(ir.view()), None)? {
    ///         ended.extend(out.ended.trajectories.iter().cloned());
    ///     }
    /// }
    /// assert_eq!(ended.len(), 1);
    /// let (_tail, rest) = pipeline.finish()?;
    /// assert!(rest.trajectories.is_empty());
    /// # Ok::<(), fluxcore::Error>(())
    /// ```
    pub fn with_keep_history(mut self, keep: bool) -> Self {
        self.tracker = self.tracker.with_keep_history(keep);
        self
    }

    /// Whether the tracker keeps the whole history (see [`Pipeline::with_keep_history`]).
    pub fn keeps_history(&self) -> bool {
        self.tracker.keeps_history()
    }

    /// The configuration as given: its object-sized values at the reference scale (the
    /// stages use [`PipelineConfig::for_object_scale`] of it at [`Pipeline::object_scale`]).
    pub fn config(&self) -> &PipelineConfig {
        &self.cfg
    }

    /// Frames between an input and its result.
    pub fn latency(&self) -> usize {
        self.flux.latency()
    }

    /// Frames given since the start (or the last reset).
    pub fn frames_in(&self) -> u64 {
        self.frames_in
    }

    /// Time spent in each stage since the start.
    pub fn stage_times(&self) -> StageTimes {
        self.times
    }

    /// The tracker stage (its correspondence graph, events so far).
    pub fn tracker(&self) -> &ObjectTracker {
        &self.tracker
    }

    /// Starts a new stream (ids start again at 1, any frame size).
    pub fn reset(&mut self) {
        self.flux.reset();
        if let Some(c) = &mut self.color {
            c.reset();
        }
        self.tracker.reset();
        self.ir_objects = ObjectCells::default();
        self.warm.clear(0, 0);
        self.with_rgb = None;
        self.frames_in = 0;
        self.times = StageTimes::default();
        if self.cfg.object_scale == ObjectScale::Auto {
            self.scale = None;
        }
    }

    /// Takes the next frame; returns the result of frame `frames_in - 1 - latency` once
    /// there is one. The colour frame, when given, must be registered with the IR frame
    /// (same size) unless the configuration has a [`homography`](PipelineConfig::homography)
    /// (then it is warped onto the IR grid, any size), and given for every frame of the
    /// stream or for none.
    ///
    /// # Errors
    /// [`Error::Modality`] when RGB is given for some frames and not others,
    /// [`Error::SizeMismatch`] for an RGB frame of another size without a homography,
    /// [`Error::RoiSize`] when the region of interest has another size, the detector's errors for
    /// a frame of another shape or type than the first, and the input errors of every
    /// stage. After an error the pipeline is unchanged and can take the next frame.
    pub fn update(
        &mut self,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
    ) -> Result<Option<FrameOutput<'_>>> {
        match (rgb, self.cfg.homography.is_some()) {
            // Warped onto the IR grid: any size.
            (Some(c), true) => {
                ir.validate()?;
                c.validate()?;
            }
            _ => check_inputs(ir, rgb)?,
        }
        if let Some(roi) = &self.roi {
            register::check_roi_size(ir.dim(), roi.dim())?;
        }
        if let Some(with) = self.with_rgb {
            if with != rgb.is_some() {
                return Err(Error::Modality {
                    frame: self.frames_in,
                    with_rgb: with,
                });
            }
        }
        if self.cfg.motion.source == MotionSource::Rgb && rgb.is_none() {
            return Err(Error::Config(
                "motion.source = \"rgb\" needs colour frames; give them, or use \"ir\" or \
                 \"fused\""
                    .into(),
            ));
        }
        if let (Some(c), Some(rgb)) = (&self.color, rgb) {
            c.check(rgb)?;
        }
        if self.frames_in == 0 {
            self.fit_scale(ir.dim())?;
        }
        let slot = (self.frames_in % self.ring_ir.len() as u64) as usize;
        let t0 = Instant::now();
        // The slot being overwritten holds a frame whose result is already out.
        OwnedFrame::store(&mut self.ring_ir[slot], ir);
        let rgb = match (rgb, &self.cfg.homography) {
            (Some(c), Some(h)) => {
                // Warped straight into the ring: no per-frame buffer.
                register::warp_rgb_into(h, c, ir.dim(), &mut self.ring_rgb[slot])?;
                let sizes = (c.dim(), ir.dim());
                if self.coverage_for != Some(sizes) {
                    let seen = register::coverage(h, c.dim(), ir.dim());
                    if let Some(col) = &mut self.color {
                        col.set_coverage(Some(seen.view()));
                    }
                    self.segmenter.set_coverage(Some(seen));
                    self.coverage_for = Some(sizes);
                }
                self.ring_rgb[slot].as_ref().map(OwnedColor::view)
            }
            (Some(c), None) => {
                OwnedColor::store(&mut self.ring_rgb[slot], c);
                Some(dispatch!(map c, a => a.reborrow()))
            }
            (None, _) => {
                self.ring_rgb[slot] = None;
                None
            }
        };
        // The IR threshold also follows the tail of the trace away from the objects last
        // seen: those of the fused mask, or its own.
        let dim = ir.dim();
        match (&mut self.color, rgb) {
            (Some(c), Some(_)) => c.mark_ir_objects(&mut self.flux, dim),
            _ if self.ir_objects.fits(dim.0, dim.1) => {
                let cells = self.flux.object_cells(dim.0, dim.1);
                cells.flags.copy_from_slice(&self.ir_objects.flags);
                cells.tail = true;
            }
            _ => {}
        }
        let windows = motion::window_reach(self.flux.config());
        // The two detectors are independent; together they keep both threads busy.
        let (color, flux) = (&mut self.color, &mut self.flux);
        let (out, visible) = rayon::join(
            || flux.push(ir),
            || match (color, rgb) {
                (Some(c), Some(rgb)) => c.push(rgb),
                _ => Ok(false),
            },
        );
        let (out, visible) = (out?, visible?);
        self.times.motion += t0.elapsed();
        self.with_rgb = Some(rgb.is_some());
        self.frames_in += 1;
        let Some(r) = out else {
            return Ok(None);
        };
        if !visible {
            let (any, morph) = &mut self.object_scratch;
            let cells = &mut self.ir_objects;
            motion::mark_object_cells(r.mask, 1, ir.dim(), cells, windows, any, morph);
        }
        let (ir_t, rgb_t) = ring_frames(&self.ring_ir, &self.ring_rgb, r.index)?;
        let back = Back {
            segmenter: &mut self.segmenter,
            tracker: &mut self.tracker,
            regions: &mut self.regions,
            times: &mut self.times,
            warm: &mut self.warm,
            standing: &mut self.standing,
        };
        let t1 = Instant::now();
        let (mask, hold) = match (&mut self.color, rgb_t) {
            (Some(c), Some(rgb_t)) if visible => {
                let ir = IrFrame {
                    frame: ir_t,
                    noise_sigma: r.noise_sigma,
                };
                c.fuse_in_place(r.mask, Some(ir), rgb_t);
                c.fused_and_hold()
            }
            _ => (r.mask, None),
        };
        back.times.motion += t1.elapsed();
        back.output(r.index, mask, ir_t, rgb_t, hold, MotionStats::of(&r))
            .map(Some)
    }

    /// Ends the stream: the results of the frames still in flight, then the trajectories
    /// and events (after the segment filter); with bounded history, only those not yet
    /// handed out by a frame (the tail's results carry some too). The pipeline is reset
    /// afterwards.
    ///
    /// # Errors
    /// The input errors of the stages (none are expected for frames already accepted).
    pub fn finish(&mut self) -> Result<(Vec<OwnedFrameOutput>, TrackingSummary)> {
        let mut outputs = Vec::new();
        let mut failure = None;
        let (ring_ir, ring_rgb) = (&self.ring_ir, &self.ring_rgb);
        let mut back = Back {
            segmenter: &mut self.segmenter,
            tracker: &mut self.tracker,
            regions: &mut self.regions,
            times: &mut self.times,
            warm: &mut self.warm,
            standing: &mut self.standing,
        };
        let t0 = Instant::now();
        let color = &mut self.color;
        if let Some(c) = color.as_mut() {
            c.flush();
        }
        let mut motion_time = Duration::ZERO;
        let mut last = t0;
        self.flux.flush_each(|r| {
            motion_time += last.elapsed();
            if failure.is_some() {
                return;
            }
            let (ir_t, rgb_t) = match ring_frames(ring_ir, ring_rgb, r.index) {
                Ok(frames) => frames,
                Err(e) => {
                    failure = Some(e);
                    return;
                }
            };
            let stats = MotionStats::of(&r);
            let fused = Instant::now();
            let (mask, hold) = match (color.as_mut(), rgb_t) {
                (Some(c), Some(rgb_t)) => {
                    let ir = IrFrame {
                        frame: ir_t,
                        noise_sigma: r.noise_sigma,
                    };
                    c.fuse_next_in_place(r.mask, Some(ir), rgb_t);
                    motion_time += fused.elapsed();
                    c.fused_and_hold()
                }
                _ => (r.mask.reborrow(), None),
            };
            let output = back
                .reborrow()
                .output(r.index, mask, ir_t, rgb_t, hold, stats)
                .map(|o| o.to_owned());
            match output {
                Ok(o) => outputs.push(o),
                Err(e) => failure = Some(e),
            }
            last = Instant::now();
        });
        self.times.motion += motion_time;
        if let Some(e) = failure {
            self.reset();
            return Err(e);
        }
        let summary = self.tracker.finish();
        let times = self.times;
        self.reset();
        self.times = times;
        Ok((outputs, summary))
    }
}
