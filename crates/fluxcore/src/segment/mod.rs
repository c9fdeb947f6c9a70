//! Motion-constrained object segmentation (Algorithm 1): coarse motion blobs `FGM` to
//! tight, separated object regions `FGR`.
//!
//! For each 8-connected region of `FGM`, independently and in parallel: fill its holes,
//! compute the fused edge stopping function `g_F` on its bounding box plus a margin, start a
//! geodesic active contour at its boundary and evolve it inwards (eq. 15) until it stops on
//! IR or colour edges; the evolved inside, constrained to the blob, may fall apart into
//! several sub-regions (Alg. 1 line 10); each is then split by shape where people join
//! (Algorithm 2). Regions get consecutive labels in `FGR` (u32, 0 background).

use ndarray::{Array2, ArrayView2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::edges::{check_inputs, EdgeConfig, EdgeIndicators, EdgeScratch};
use crate::error::{Error, Result};
use crate::frame::{ColorView, FrameView, Rect};
use crate::levelset::{ContourConfig, ContourSolver};
use crate::morphology::{fill_holes_slice, label_slice, MorphScratch};
use crate::motion::ColorHold;
use crate::shape::{split_slice, SplitConfig, SplitScratch};

mod hold;
mod warm;

use hold::HoldScratch;
pub(crate) use hold::IrBackground;
pub(crate) use warm::{WarmStart, WARM_MIN_AGE};
use warm::{WARM_KEEP, ZONE_CLEAR, ZONE_CORE, ZONE_MARGIN, ZONE_NONE, ZONE_UNSURE};

/// Parameters of the whole segmentation stage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentConfig {
    /// Edge indicators and their fusion (Section IV).
    pub edges: EdgeConfig,
    /// Contour evolution (Section III-A).
    pub contour: ContourConfig,
    /// Shape-based split (Section V).
    pub split: SplitConfig,
    /// Options of the stage itself.
    pub stage: StageConfig,
}

impl SegmentConfig {
    /// The paper's segmentation (Sections III–V): fixed contrast scales.
    pub fn paper() -> Self {
        SegmentConfig {
            edges: EdgeConfig {
                ir_noise_contrast: 0.0,
                ..EdgeConfig::default()
            },
            stage: StageConfig {
                warm_start: false,
                ir_hold_sigmas: 0.0,
                ..StageConfig::default()
            },
            split: SplitConfig {
                min_part_aspect: 0.0,
                ..SplitConfig::default()
            },
            ..SegmentConfig::default()
        }
    }
}

/// Options of the segmentation stage around its three steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StageConfig {
    /// Fill the holes of each motion blob before the contour starts (Alg. 1 line 7).
    pub fill_holes: bool,
    /// Run the active contours; off, `FGR` is the (hole-filled) `FGM` split by shape
    /// (an ablation).
    pub active_contours: bool,
    /// Sub-regions with fewer pixels are dropped.
    pub min_area: usize,
    /// Inside the [`Pipeline`](crate::Pipeline) with colour motion, contours do not cross
    /// pixels whose colour differs from the motion stage's background as an object's does
    /// (beyond noise, and not as light changes it): the contour sheds the background a
    /// motion blob covers and stops on the object even where its edges are weak. Off by
    /// default: it keeps heads and limbs on a noisy IR sensor whose edges are lost in the
    /// noise (the `noisy` scene), but the running-mean background is not yet reliable
    /// enough elsewhere (ghosts of objects in the first frames; `docs/design.md`).
    pub background_hold: bool,
    /// Inside the [`Pipeline`](crate::Pipeline) with `track.stationary` on, contours do
    /// not cross pixels whose IR differs from the tracker's IR background as the blob's
    /// object does: where the 3x3 window mean of `IR - background` is beyond this many of
    /// its noise sigmas, has the sign of the blob's contrast and at least half of it
    /// (`hold.rs`). It keeps the heads and legs of people on a noisy IR sensor, whose edges
    /// drown in the noise. A region the hold alone made (one that touches no object of the
    /// last frame and where the contour without the hold finds nothing) is dropped: what
    /// the background model holds of an object's halo or of an object it learnt before
    /// the object was found must not become objects. 3 (the default) is the value measured
    /// in `docs/design.md`; 0 turns it off (the paper preset).
    pub ir_hold_sigmas: f32,
    /// Inside the [`Pipeline`](crate::Pipeline), a blob holding objects tracked for a few
    /// frames starts its contour `warm_margin` outside their previous pixels moved by their
    /// Kalman prediction instead of at its own boundary, so that a few iterations refine it
    /// (see `warm.rs`); anything new in the blob still starts from its boundary. Off by
    /// default: it takes 2–3 times fewer iterations, but where an object's edges are weak
    /// (a uniform car body, a noisy or cold IR sensor) a part lost in one frame is not found
    /// again in the next (`docs/design.md`).
    pub warm_start: bool,
    /// Margin of the warm start around a predicted object, as a fraction of the square root
    /// of its area (at least 2 pixels): how much an object's outline may change in one frame
    /// beyond its predicted motion.
    pub warm_margin: f32,
    /// How far around a predicted object, in margins, the blob counts as background by the
    /// prediction; beyond it, a blob's pixels start from the blob's boundary.
    pub warm_reach: f32,
}

impl Default for StageConfig {
    fn default() -> Self {
        StageConfig {
            fill_holes: true,
            active_contours: true,
            min_area: 20,
            background_hold: false,
            ir_hold_sigmas: 3.0,
            warm_start: false,
            warm_margin: 0.12,
            warm_reach: 3.0,
        }
    }
}

impl SegmentConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        self.edges.validate()?;
        self.contour.validate()?;
        self.split.validate()?;
        let stage = &self.stage;
        if !(stage.ir_hold_sigmas.is_finite() && (0.0..=100.0).contains(&stage.ir_hold_sigmas)) {
            return Err(Error::Config(format!(
                "ir_hold_sigmas must be in [0, 100] (0 turns the IR hold off), got {}",
                stage.ir_hold_sigmas
            )));
        }
        if !(stage.warm_margin.is_finite() && stage.warm_margin > 0.0 && stage.warm_margin <= 2.0) {
            return Err(Error::Config(format!(
                "warm_margin must be in (0, 2] (a fraction of an object's size), got {}",
                stage.warm_margin
            )));
        }
        if !(stage.warm_reach.is_finite() && (1.0..=20.0).contains(&stage.warm_reach)) {
            return Err(Error::Config(format!(
                "warm_reach must be in [1, 20] margins, got {}",
                stage.warm_reach
            )));
        }
        if self.stage.min_area > 1_000_000 {
            return Err(Error::Config(format!(
                "min_area must be at most 1000000 pixels, got {}",
                self.stage.min_area
            )));
        }
        Ok(())
    }
}

/// Counters of one frame's segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SegmentStats {
    /// Regions (connected components) of the motion mask.
    pub blobs: usize,
    /// Regions of the result.
    pub regions: usize,
    /// Contour iterations, summed over the blobs.
    pub iterations: usize,
    /// Blobs whose contour converged before the iteration cap.
    pub converged: usize,
    /// Regions split by shape.
    pub splits: usize,
    /// Blobs whose contour started from the tracked objects' predictions (warm start).
    pub warm_starts: usize,
    /// Warm-started blobs evolved again from their boundary, their result having lost too
    /// much of the prediction.
    pub warm_fallbacks: usize,
}

/// The work of one blob; its buffers are kept for the next frames.
#[derive(Debug, Default, Clone)]
struct BlobJob {
    rect: Rect,
    label: u32,
    mask: Vec<bool>,
    g: Vec<f32>,
    /// `g` with the held pixels stopped, when the background holds the contour.
    speed: Vec<f32>,
    evolved: Vec<bool>,
    /// The warm start's initial inside, and the zones of the warm-start map on the box.
    start: Vec<bool>,
    sub: Vec<u32>,
    region: Vec<bool>,
    parts: Vec<u32>,
    local: Vec<u32>,
    n_out: u32,
    iterations: usize,
    converged: bool,
    splits: usize,
    warm: bool,
    fallback: bool,
    edge: EdgeScratch,
    hold: HoldScratch,
    /// Per region of the evolved mask, whether the IR hold alone made it (see
    /// `IrBackground::unconfirmed`), and its pixels the contour without the hold keeps.
    unconfirmed: Vec<bool>,
    found: Vec<usize>,
    /// The contour without the hold, where a region needs it.
    plain: Vec<bool>,
    solver: ContourSolver,
    split: SplitScratch,
    morph: MorphScratch,
    areas: Vec<usize>,
}

/// What the [`Pipeline`](crate::Pipeline) knows of the stream beside the frame itself,
/// for the options that need it (all `None` for a [`Segmenter`] on its own).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct StreamInputs<'a> {
    /// The colour background (`background_hold`).
    pub(crate) hold: Option<ColorHold<'a>>,
    /// The tracked objects' predictions (`warm_start`).
    pub(crate) warm: Option<&'a WarmStart>,
    /// The tracker's IR background (`ir_hold_sigmas`).
    pub(crate) ir_hold: Option<IrBackground<'a>>,
}

/// Inputs shared by every blob of a frame.
struct FrameCtx<'a, 'i, 'c> {
    ir: FrameView<'i>,
    rgb: Option<ColorView<'c>>,
    fgm_labels: &'a [u32],
    width: usize,
    edges: &'a EdgeIndicators,
    cfg: &'a SegmentConfig,
    hold: Option<ColorHold<'a>>,
    /// The warm-start zones of the frame (`warm.rs`), when objects were predicted.
    warm: Option<&'a [u8]>,
    /// The tracker's IR background, for the IR hold (`hold.rs`).
    ir_hold: Option<IrBackground<'a>>,
}

impl BlobJob {
    /// Fills `start` with the blob's pixels outside the clear zone of the warm-start map and
    /// returns the blob's predicted pixels (its core zone); `None` (`start` is then not to
    /// be used) when there is no map, the blob touches an unsure zone, or too little of a
    /// prediction falls in it.
    fn warm_start(&mut self, ctx: &FrameCtx<'_, '_, '_>) -> Option<usize> {
        let zones = ctx.warm?;
        let r = self.rect;
        let rw = r.width();
        self.start.clear();
        let (mut core, mut unsure) = (0, false);
        for (y, mask) in (r.y0..r.y1).zip(self.mask.chunks_exact(rw.max(1))) {
            let row = &zones[y * ctx.width + r.x0..y * ctx.width + r.x1];
            for (&z, &m) in row.iter().zip(mask) {
                core += usize::from(m && z == ZONE_CORE);
                unsure |= m && z == ZONE_UNSURE;
                self.start.push(m && z != ZONE_CLEAR);
            }
        }
        (!unsure && core >= ctx.cfg.stage.min_area.max(1)).then_some(core)
    }

    /// Pixels of the (motion-constrained) result in the margin or core zones, and beyond
    /// every prediction's reach.
    fn kept_near_prediction(&self, zones: &[u8], width: usize) -> (usize, usize) {
        let r = self.rect;
        let rw = r.width();
        let (mut kept, mut beyond) = (0, 0);
        for (y, (evolved, mask)) in (r.y0..r.y1).zip(
            self.evolved
                .chunks_exact(rw.max(1))
                .zip(self.mask.chunks_exact(rw.max(1))),
        ) {
            let row = &zones[y * width + r.x0..y * width + r.x1];
            for ((&z, &e), &m) in row.iter().zip(evolved).zip(mask) {
                kept += usize::from(e && m && z >= ZONE_MARGIN);
                beyond += usize::from(e && m && z == ZONE_NONE);
            }
        }
        (kept, beyond)
    }

    /// Marks in `unconfirmed` the regions of the evolved mask (`sub`) that the IR hold
    /// `ir_hold` alone made: those that touch no object of the last frame and where the
    /// contour evolved again without the hold keeps fewer than `min_area` pixels. The
    /// second evolution runs only for a blob that has such a region.
    fn confirm_held_regions(
        &mut self,
        ir_hold: Option<IrBackground<'_>>,
        ctx: &FrameCtx<'_, '_, '_>,
        n_sub: usize,
        min_area: usize,
    ) {
        let Some(bg) = ir_hold else {
            self.unconfirmed.clear();
            self.unconfirmed.resize(n_sub + 1, false);
            return;
        };
        bg.unconfirmed(self.rect, &self.sub, n_sub, &mut self.unconfirmed);
        if !(1..=n_sub).any(|j| self.unconfirmed[j] && self.areas[j] >= min_area) {
            return;
        }
        let (rw, rh) = (self.rect.width(), self.rect.height());
        self.plain.clear();
        self.plain.resize(rw * rh, false);
        let plain = self.solver.evolve(
            &self.g,
            rw,
            rh,
            &self.mask,
            &ctx.cfg.contour,
            &mut self.plain,
        );
        self.iterations += plain.iterations;
        self.found.clear();
        self.found.resize(n_sub + 1, 0);
        for ((&l, &p), &m) in self.sub.iter().zip(&self.plain).zip(&self.mask) {
            self.found[l as usize] += usize::from(p && m);
        }
        for (u, &f) in self.unconfirmed.iter_mut().zip(&self.found) {
            *u &= f < min_area;
        }
    }

    fn run(&mut self, ctx: &FrameCtx<'_, '_, '_>) {
        let r = self.rect;
        let (rw, rh) = (r.width(), r.height());
        let n = rw * rh;
        self.mask.clear();
        for y in r.y0..r.y1 {
            let row = &ctx.fgm_labels[y * ctx.width + r.x0..y * ctx.width + r.x1];
            self.mask.extend(row.iter().map(|&l| l == self.label));
        }
        if ctx.cfg.stage.fill_holes {
            fill_holes_slice(&mut self.mask, rw, rh, &mut self.morph);
        }
        self.evolved.clear();
        self.evolved.resize(n, false);
        self.iterations = 0;
        self.converged = true;
        self.splits = 0;
        self.warm = false;
        self.fallback = false;
        let stage = &ctx.cfg.stage;
        let ir_hold = ctx
            .ir_hold
            .filter(|_| stage.active_contours && stage.ir_hold_sigmas > 0.0);
        if stage.active_contours {
            let core = self.warm_start(ctx);
            self.g.resize(n, 0.0);
            ctx.edges
                .fused_rect(ctx.ir, ctx.rgb, r, &mut self.edge, &mut self.g);
            // `g` itself stays the edge map: the tracker reads it.
            let colour = match (ctx.hold, ctx.rgb) {
                (Some(hold), Some(rgb)) if ctx.cfg.stage.background_hold => Some((hold, rgb)),
                _ => None,
            };
            let speed = if colour.is_some() || ir_hold.is_some() {
                self.speed.clear();
                self.speed.extend_from_slice(&self.g);
                if let Some((hold, rgb)) = colour {
                    hold.stop(rgb, r, ctx.width, &mut self.speed);
                }
                if let Some(bg) = ir_hold {
                    let sigmas = ctx.cfg.stage.ir_hold_sigmas;
                    bg.stop(
                        ctx.ir,
                        r,
                        &self.mask,
                        sigmas,
                        &mut self.hold,
                        &mut self.speed,
                    );
                }
                &self.speed
            } else {
                &self.g
            };
            let contour = &ctx.cfg.contour;
            // A warm start has only its margin to cross: a budget of the same evolution time
            // would let it eat on through weak edges, where the blob start is still crossing
            // the smear.
            let warm_cfg = ContourConfig {
                max_iterations: core.map_or(contour.max_iterations, |a| {
                    warm::iteration_budget(a, &ctx.cfg.stage, contour)
                }),
                ..*contour
            };
            let mut stats = match core {
                Some(_) => {
                    self.solver
                        .evolve(speed, rw, rh, &self.start, &warm_cfg, &mut self.evolved)
                }
                None => self
                    .solver
                    .evolve(speed, rw, rh, &self.mask, contour, &mut self.evolved),
            };
            if let (Some(core), Some(zones)) = (core, ctx.warm) {
                // The result must keep the predicted objects (a shape that changed beyond the
                // margin, or a prediction gone wrong, is cut by the start) and hold nothing
                // new; otherwise the blob is evolved again from its boundary.
                let (kept, beyond) = self.kept_near_prediction(zones, ctx.width);
                if kept as f32 >= WARM_KEEP * core as f32 && beyond < ctx.cfg.stage.min_area.max(1)
                {
                    self.warm = true;
                } else {
                    self.fallback = true;
                    let again =
                        self.solver
                            .evolve(speed, rw, rh, &self.mask, contour, &mut self.evolved);
                    stats.iterations += again.iterations;
                    stats.converged = again.converged;
                }
            }
            self.iterations = stats.iterations;
            self.converged = stats.converged;
            // Motion constraint: the contour never claims pixels outside its blob.
            for (e, &m) in self.evolved.iter_mut().zip(&self.mask) {
                *e &= m;
            }
        } else {
            self.evolved.copy_from_slice(&self.mask);
        }
        self.sub.resize(n, 0);
        let n_sub = label_slice(&self.evolved, rw, rh, &mut self.sub, &mut self.morph);
        self.areas.clear();
        self.areas.resize(n_sub as usize + 1, 0);
        for &l in &self.sub {
            self.areas[l as usize] += 1;
        }
        let min_area = ctx.cfg.stage.min_area.max(1);
        self.confirm_held_regions(ir_hold, ctx, n_sub as usize, min_area);
        self.local.clear();
        self.local.resize(n, 0);
        self.parts.resize(n, 0);
        self.n_out = 0;
        for j in 1..=n_sub {
            if self.areas[j as usize] < min_area || self.unconfirmed[j as usize] {
                continue;
            }
            self.region.clear();
            self.region.extend(self.sub.iter().map(|&l| l == j));
            let k = split_slice(
                &self.region,
                rw,
                rh,
                &ctx.cfg.split,
                &mut self.split,
                &mut self.parts,
            );
            if k > 1 {
                self.splits += 1;
            }
            for (o, &p) in self.local.iter_mut().zip(&self.parts) {
                if p > 0 {
                    *o = self.n_out + p;
                }
            }
            self.n_out += k;
        }
    }
}

/// The fused edge map `g_F` of one frame, for a later stage that needs it on boxes inside
/// the segmented blobs (the tracker's merged groups): copied from the blob the segmenter
/// computed it on, computed with the same edge stage where none holds the box. Both give
/// the same values, since `g_F` at a pixel does not depend on the box it is computed on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FusedEdges<'a, 'i, 'c> {
    edges: &'a EdgeIndicators,
    blobs: &'a [BlobJob],
    ir: FrameView<'i>,
    rgb: Option<ColorView<'c>>,
}

impl<'a, 'i, 'c> FusedEdges<'a, 'i, 'c> {
    /// Computes every box with `edges` (no segmented blobs to read from).
    pub(crate) fn compute(
        edges: &'a EdgeIndicators,
        ir: FrameView<'i>,
        rgb: Option<ColorView<'c>>,
    ) -> Self {
        FusedEdges {
            edges,
            blobs: &[],
            ir,
            rgb,
        }
    }

    /// The IR frame.
    pub(crate) fn ir(&self) -> FrameView<'i> {
        self.ir
    }

    /// The colour frame, if any.
    pub(crate) fn rgb(&self) -> Option<ColorView<'c>> {
        self.rgb
    }

    /// `g_F` on `rect` (row-major, `rect.area()` values), as
    /// [`EdgeIndicators::fused_rect`] gives it.
    pub(crate) fn fill(&self, rect: Rect, scratch: &mut EdgeScratch, g_f: &mut [f32]) {
        let holds = |b: &&BlobJob| {
            let r = b.rect;
            r.y0 <= rect.y0 && r.x0 <= rect.x0 && rect.y1 <= r.y1 && rect.x1 <= r.x1
        };
        let Some(blob) = self.blobs.iter().find(holds) else {
            self.edges.fused_rect(self.ir, self.rgb, rect, scratch, g_f);
            return;
        };
        let (r, rw, bw) = (blob.rect, rect.width(), blob.rect.width());
        for (y, out) in (rect.y0..rect.y1).zip(g_f.chunks_exact_mut(rw.max(1))) {
            let start = (y - r.y0) * bw + rect.x0 - r.x0;
            out.copy_from_slice(&blob.g[start..start + rw]);
        }
    }
}

/// The segmentation stage: a validated config and buffers reused from frame to frame.
///
/// ```rust
/// use fluxcore::{FrameView, SegmentConfig, Segmenter};
/// use ndarray::Array2;
///
/// // A warm 16 x 24 block on a cool background, and a motion mask a little larger.
/// let ir = Array2::from_shape_fn((60, 80), |(y, x)| {
///     if (20..44).contains(&y) && (30..46).contains(&x) { 200u8 } else { 40 }
/// });
/// let motion = Array2::from_shape_fn((60, 80), |(y, x)| (17..47).contains(&y) && (27..49).contains(&x));
/// let mut seg = Segmenter::new(SegmentConfig::default())?;
/// let (labels, stats) = seg.segment(FrameView::U8(ir.view()), None, motion.view())?;
/// assert_eq!(stats.regions, 1);
/// assert!(labels[[32, 38]] == 1 && labels[[18, 28]] == 0);
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Segmenter {
    cfg: SegmentConfig,
    edges: EdgeIndicators,
    jobs: Vec<BlobJob>,
    fgm: Vec<bool>,
    fgm_labels: Vec<u32>,
    morph: MorphScratch,
    /// Blobs of the last frame, whose `g` maps are that frame's.
    n_blobs: usize,
}

impl Segmenter {
    /// Validates `cfg` and builds the stage.
    ///
    /// # Errors
    /// [`Error::Config`] when a value is out of range.
    pub fn new(cfg: SegmentConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(Segmenter {
            edges: EdgeIndicators::new(cfg.edges)?,
            cfg,
            jobs: Vec::new(),
            fgm: Vec::new(),
            fgm_labels: Vec::new(),
            morph: MorphScratch::default(),
            n_blobs: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SegmentConfig {
        &self.cfg
    }

    /// The edge indicator stage this segmenter uses.
    pub fn edge_indicators(&self) -> &EdgeIndicators {
        &self.edges
    }

    /// Takes the IR sensor's noise for the next frames' edges (see
    /// [`EdgeConfig::ir_noise_contrast`]).
    pub fn set_ir_noise(&mut self, sigma: f32) {
        self.edges.set_ir_noise(sigma);
    }

    /// Where the colour frames show the scene, when they are warped onto the IR grid
    /// ([`EdgeIndicators::set_coverage`]).
    pub fn set_coverage(&mut self, coverage: Option<Array2<bool>>) {
        self.edges.set_coverage(coverage);
    }

    /// `g_F` of the frame last segmented, as the segmenter computed it around each blob.
    pub(crate) fn fused_edges<'i, 'c>(
        &self,
        ir: FrameView<'i>,
        rgb: Option<ColorView<'c>>,
    ) -> FusedEdges<'_, 'i, 'c> {
        let blobs: &[BlobJob] = if self.cfg.stage.active_contours {
            &self.jobs[..self.n_blobs]
        } else {
            &[]
        };
        FusedEdges {
            edges: &self.edges,
            blobs,
            ir,
            rgb,
        }
    }

    /// Segments one frame: `FGR` as a new label image.
    ///
    /// # Errors
    /// As [`Segmenter::segment_into`].
    pub fn segment(
        &mut self,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        motion: ArrayView2<'_, bool>,
    ) -> Result<(Array2<u32>, SegmentStats)> {
        let mut labels = Array2::zeros(ir.dim());
        let stats = self.segment_into(ir, rgb, motion, &mut labels)?;
        Ok((labels, stats))
    }

    /// Segments one frame into `labels` (`H x W`, overwritten; 0 background, regions
    /// `1..=regions`).
    ///
    /// # Errors
    /// [`Error::EmptyFrame`], [`Error::NonFinite`], [`Error::SizeMismatch`] when the colour
    /// frame, the motion mask or `labels` differ in size from the IR frame, and
    /// [`Error::Config`] for a colour frame without 3 channels.
    pub fn segment_into(
        &mut self,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        motion: ArrayView2<'_, bool>,
        labels: &mut Array2<u32>,
    ) -> Result<SegmentStats> {
        check_inputs(ir, rgb)?;
        self.segment_into_unchecked(ir, rgb, motion, labels, StreamInputs::default())
    }

    /// [`Segmenter::segment_into`] for inputs already checked with [`check_inputs`].
    pub(crate) fn segment_into_unchecked(
        &mut self,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        motion: ArrayView2<'_, bool>,
        labels: &mut Array2<u32>,
        stream: StreamInputs<'_>,
    ) -> Result<SegmentStats> {
        self.n_blobs = 0;
        let (h, w) = ir.dim();
        for (what, dim) in [
            ("the motion mask", motion.dim()),
            ("the label image", labels.dim()),
        ] {
            if dim != (h, w) {
                return Err(Error::SizeMismatch {
                    what,
                    expected_height: h,
                    expected_width: w,
                    got_height: dim.0,
                    got_width: dim.1,
                });
            }
        }
        self.fgm.clear();
        match motion.as_slice() {
            Some(m) => self.fgm.extend_from_slice(m),
            None => self.fgm.extend(motion.iter().copied()),
        }
        self.fgm_labels.resize(h * w, 0);
        let n_blobs = label_slice(&self.fgm, w, h, &mut self.fgm_labels, &mut self.morph) as usize;
        // Bounding boxes of the blobs.
        if self.jobs.len() < n_blobs {
            self.jobs.resize_with(n_blobs, BlobJob::default);
        }
        for (k, job) in self.jobs[..n_blobs].iter_mut().enumerate() {
            job.label = k as u32 + 1;
            job.rect = Rect {
                y0: usize::MAX,
                x0: usize::MAX,
                y1: 0,
                x1: 0,
            };
        }
        // Most of the frame is background: whole chunks of it are skipped with one
        // vectorised test.
        const SKIP: usize = 32;
        for y in 0..h {
            let row = &self.fgm_labels[y * w..(y + 1) * w];
            for (c, chunk) in row.chunks(SKIP).enumerate() {
                if chunk.iter().fold(0, |a, &l| a | l) == 0 {
                    continue;
                }
                for (k, &l) in chunk.iter().enumerate() {
                    if l > 0 {
                        let x = c * SKIP + k;
                        let r = &mut self.jobs[l as usize - 1].rect;
                        r.y0 = r.y0.min(y);
                        r.y1 = r.y1.max(y + 1);
                        r.x0 = r.x0.min(x);
                        r.x1 = r.x1.max(x + 1);
                    }
                }
            }
        }
        let margin = self.cfg.contour.margin.max(1);
        for job in &mut self.jobs[..n_blobs] {
            job.rect = job.rect.expand_clipped(margin, h, w);
        }
        let ctx = FrameCtx {
            ir,
            rgb,
            fgm_labels: &self.fgm_labels,
            width: w,
            edges: &self.edges,
            cfg: &self.cfg,
            hold: stream.hold,
            warm: stream
                .warm
                .filter(|_| self.cfg.stage.warm_start)
                .and_then(|m| m.zones())
                .filter(|z| z.len() == h * w),
            ir_hold: stream.ir_hold,
        };
        self.jobs[..n_blobs]
            .par_iter_mut()
            .with_max_len(1)
            .for_each(|job| job.run(&ctx));
        self.n_blobs = n_blobs;
        // Paste the blobs' regions with consecutive labels (blobs are disjoint, and so are
        // their results, which stay inside them).
        let out = labels
            .as_slice_mut()
            .ok_or_else(|| Error::Config("the label image must be contiguous".into()))?;
        out.fill(0);
        let mut stats = SegmentStats {
            blobs: n_blobs,
            ..SegmentStats::default()
        };
        let mut next = 0u32;
        for job in &self.jobs[..n_blobs] {
            let r = job.rect;
            let rw = r.width();
            for y in r.y0..r.y1 {
                let src = &job.local[(y - r.y0) * rw..(y - r.y0 + 1) * rw];
                let dst = &mut out[y * w + r.x0..y * w + r.x1];
                for (d, &s) in dst.iter_mut().zip(src) {
                    if s > 0 {
                        *d = next + s;
                    }
                }
            }
            next += job.n_out;
            stats.iterations += job.iterations;
            stats.converged += usize::from(job.converged);
            stats.splits += job.splits;
            stats.warm_starts += usize::from(job.warm);
            stats.warm_fallbacks += usize::from(job.fallback);
        }
        stats.regions = next as usize;
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

    /// Two bright people-sized ellipses on a dark noisy background, and a motion blob
    /// around each that is 6 pixels too large.
    fn two_people() -> (Array2<u8>, Array3<u8>, Array2<bool>, Array2<u32>) {
        let (h, w) = (80, 100);
        let inside =
            |x: f32, y: f32, cx: f32| ((x - cx) / 6.0).powi(2) + ((y - 40.0) / 18.0).powi(2) <= 1.0;
        let truth = Array2::from_shape_fn((h, w), |(y, x)| {
            let (x, y) = (x as f32, y as f32);
            if inside(x, y, 30.0) {
                1
            } else if inside(x, y, 70.0) {
                2
            } else {
                0
            }
        });
        let ir = truth.mapv(|l| if l > 0 { 150u8 } else { 90 });
        let rgb = Array3::from_shape_fn((h, w, 3), |(y, x, c)| {
            if truth[(y, x)] > 0 {
                [200u8, 40, 40][c]
            } else {
                [90u8, 120, 90][c]
            }
        });
        let motion = Array2::from_shape_fn((h, w), |(y, x)| {
            let (x, y) = (x as f32, y as f32);
            let big = |cx: f32| ((x - cx) / 12.0).powi(2) + ((y - 40.0) / 24.0).powi(2) <= 1.0;
            big(30.0) || big(70.0)
        });
        (ir, rgb, motion, truth)
    }

    #[test]
    fn contours_shrink_blobs_onto_the_objects(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (ir, rgb, motion, truth) = two_people();
        let mut seg = Segmenter::new(SegmentConfig::default())?;
        let (labels, stats) = seg.segment(
            FrameView::U8(ir.view()),
            Some(ColorView::U8(rgb.view())),
            motion.view(),
        )?;
        assert_eq!(stats.blobs, 2);
        assert_eq!(stats.regions, 2);
        let fg = labels.mapv(|l| l > 0);
        let gt = truth.mapv(|l| l > 0);
        let inter = fg.iter().zip(&gt).filter(|(&a, &b)| a && b).count() as f32;
        let dice = 2.0 * inter
            / (fg.iter().filter(|&&v| v).count() + gt.iter().filter(|&&v| v).count()) as f32;
        let dice_motion = 2.0 * motion.iter().zip(&gt).filter(|(&a, &b)| a && b).count() as f32
            / (motion.iter().filter(|&&v| v).count() + gt.iter().filter(|&&v| v).count()) as f32;
        assert!(
            dice > 0.9 && dice > dice_motion + 0.2,
            "{dice} vs {dice_motion}"
        );
        // IR only gives the same objects here (both edges are in IR too).
        let (ir_only, _) = seg.segment(FrameView::U8(ir.view()), None, motion.view())?;
        assert_eq!(*ir_only.iter().max().ok_or("no labels")?, 2);
        Ok(())
    }

    #[test]
    fn bad_inputs_are_errors() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (ir, rgb, motion, _) = two_people();
        let mut seg = Segmenter::new(SegmentConfig::default())?;
        let small = rgb.slice(ndarray::s![..40, .., ..]);
        let e = seg
            .segment(
                FrameView::U8(ir.view()),
                Some(ColorView::U8(small)),
                motion.view(),
            )
            .unwrap_err();
        assert!(
            matches!(
                e,
                Error::SizeMismatch {
                    what: "the colour frame",
                    ..
                }
            ),
            "{e}"
        );
        let m = motion.slice(ndarray::s![.., ..50]);
        let e = seg.segment(FrameView::U8(ir.view()), None, m).unwrap_err();
        assert!(
            matches!(
                e,
                Error::SizeMismatch {
                    what: "the motion mask",
                    ..
                }
            ),
            "{e}"
        );
        let nan = ir.mapv(f32::from);
        let mut nan = nan;
        nan[(3, 4)] = f32::NAN;
        let e = seg
            .segment(FrameView::F32(nan.view()), None, motion.view())
            .unwrap_err();
        assert!(matches!(e, Error::NonFinite { row: 3, col: 4, .. }), "{e}");
        let bad = SegmentConfig {
            contour: ContourConfig {
                c: -1.0,
                ..ContourConfig::default()
            },
            ..SegmentConfig::default()
        };
        assert!(matches!(Segmenter::new(bad), Err(Error::Config(_))));
        // Still usable after the errors; an empty mask gives no regions.
        let none = Array2::from_elem(motion.dim(), false);
        let (labels, stats) = seg.segment(FrameView::U8(ir.view()), None, none.view())?;
        assert_eq!(stats.regions, 0);
        assert!(labels.iter().all(|&l| l == 0));
        Ok(())
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (ir, rgb, motion, _) = two_people();
        let run = |threads: usize| -> std::result::Result<_, Box<dyn std::error::Error>> {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?;
            let labels = pool.install(|| -> Result<_> {
                let mut seg = Segmenter::new(SegmentConfig::default())?;
                let (labels, _) = seg.segment(
                    FrameView::U8(ir.view()),
                    Some(ColorView::U8(rgb.view())),
                    motion.view(),
                )?;
                Ok(labels)
            })?;
            Ok(labels)
        };
        assert_eq!(run(1)?, run(3)?);
        Ok(())
    }
}
