//! Warm start of the contours from the previous frame's objects (temporal coherence).
//!
//! A contour started at a motion blob's boundary crosses the whole smear of the flux
//! tensor's window before it reaches the object (about 80 iterations at 320x240). An object
//! tracked for a few frames is already known: its pixels in the previous frame, moved by its
//! Kalman prediction, are where it will be, up to how its shape changes in one frame. So the
//! contour of such a blob starts a margin outside that prediction instead, and a few
//! iterations refine it.
//!
//! The [`WarmStart`] map gives every pixel one of four zones:
//!
//! * [`ZONE_CORE`]: a predicted object's pixels;
//! * [`ZONE_MARGIN`]: within `margin` of one (the margin grows with the object's size,
//!   `warm_margin * sqrt(area)`, so the same default serves every resolution);
//! * [`ZONE_CLEAR`]: farther, but within `warm_reach` margins: background by the prediction;
//! * [`ZONE_NONE`]: no prediction near;
//! * [`ZONE_UNSURE`]: within the reach of a track whose prediction is not sure (just born,
//!   coasting, occluded in a group, standing).
//!
//! A blob's start is its pixels outside the clear zone: the margin around the predicted
//! objects, and whatever lies beyond the reach (its contour then shrinks from the blob's
//! boundary as before). The blob is evolved from its whole boundary instead when
//!
//! * no predicted object falls in it, or it touches an unsure zone (a person coming out of a
//!   group behind another must not fall in the other's clear zone);
//! * its warm-started result keeps less than [`WARM_KEEP`] of the predicted pixels (the
//!   object changed more than the margin allows), or has `min_area` pixels beyond every
//!   margin (something new entered the blob: the clear zone would have cut it).
//!
//! The warm start's iteration cap is the time to cross a few margins ([`iteration_budget`]):
//! with the blob start's whole budget a contour would eat on through weak edges.
//!
//! What it still lacks (why it is off by default): a part of an object lost in one frame
//! lies in the clear zone of the next and is not found again while the object is tracked.

use ndarray::{ArrayView2, ArrayViewMut2};

use crate::error::Result;
use crate::frame::Rect;
use crate::levelset::{signed_distance, ContourConfig, EdtScratch};
use crate::track::SupportMap;

use super::StageConfig;

/// No predicted object near.
pub(crate) const ZONE_NONE: u8 = 0;
/// Near a predicted object, beyond its margin: background by the prediction.
pub(crate) const ZONE_CLEAR: u8 = 1;
/// Within the margin of a predicted object: the contour starts here.
pub(crate) const ZONE_MARGIN: u8 = 2;
/// A predicted object's pixels.
pub(crate) const ZONE_CORE: u8 = 3;
/// Near a track whose prediction is not sure: no warm start.
pub(crate) const ZONE_UNSURE: u8 = 4;

/// Share of a blob's predicted pixels (its core zone) the warm-started result must keep;
/// below it the blob is evolved again from its boundary.
pub(crate) const WARM_KEEP: f32 = 0.9;

/// Evolution time of a warm start, in margins crossed at speed `c`: the margin itself and
/// the settling on the edge.
const WARM_TIME_MARGINS: f32 = 4.0;

/// The largest time step of the contour (where `g` reaches 1; `levelset`'s curvature bound).
const DT_MAX: f32 = 1.0 / 3.0;

/// Frames a track must have been seen in before its prediction starts a contour: its
/// Kalman velocity needs a few measurements.
pub(crate) const WARM_MIN_AGE: usize = 3;

/// Smallest margin, pixels: a contour needs a pixel or two of background to settle on the
/// object's edge from outside.
const MIN_MARGIN: f32 = 2.0;

/// The margin around a predicted object of `area` pixels.
fn margin(area: usize, cfg: &StageConfig) -> f32 {
    (cfg.warm_margin * (area as f32).sqrt())
        .max(MIN_MARGIN)
        .ceil()
}

/// Iteration cap of a warm-started blob whose predicted pixels number `core`:
/// [`WARM_TIME_MARGINS`] margins of evolution time, at most the blob start's cap.
pub(crate) fn iteration_budget(core: usize, cfg: &StageConfig, contour: &ContourConfig) -> usize {
    let time = WARM_TIME_MARGINS * margin(core, cfg) / contour.c;
    ((time / DT_MAX).ceil() as usize).clamp(1, contour.max_iterations)
}

/// The zone map of the next frame's warm start, with the buffers that build it.
#[derive(Debug, Clone, Default)]
pub struct WarmStart {
    zone: Vec<u8>,
    width: usize,
    height: usize,
    objects: usize,
    mask: Vec<bool>,
    phi: Vec<f32>,
    edt: EdtScratch,
}

impl WarmStart {
    /// Forgets every prediction; the map is then `height x width`.
    pub(crate) fn clear(&mut self, height: usize, width: usize) {
        self.zone.clear();
        self.zone.resize(height * width, ZONE_NONE);
        self.width = width;
        self.height = height;
        self.objects = 0;
    }

    /// The zone map (row-major, `height x width`), when at least one object was predicted.
    pub(crate) fn zones(&self) -> Option<&[u8]> {
        (self.objects > 0).then_some(self.zone.as_slice())
    }

    /// Adds one object predicted at `support` moved by `(dy, dx)`; an unsure prediction
    /// only marks its surroundings.
    ///
    /// # Errors
    /// Only an internal shape error of the distance transform.
    pub(crate) fn add(
        &mut self,
        support: &SupportMap,
        shift: (i64, i64),
        sure: bool,
        cfg: &StageConfig,
    ) -> Result<()> {
        if support.area == 0 {
            return Ok(());
        }
        let margin = margin(support.area, cfg);
        let reach = (margin * cfg.warm_reach).ceil();
        let pad = reach as i64 + 1;
        let r = support.rect;
        let (h, w) = (self.height as i64, self.width as i64);
        // The moved box plus the reach, clipped to the frame.
        let y0 = (r.y0 as i64 + shift.0 - pad).clamp(0, h);
        let y1 = (r.y1 as i64 + shift.0 + pad).clamp(0, h);
        let x0 = (r.x0 as i64 + shift.1 - pad).clamp(0, w);
        let x1 = (r.x1 as i64 + shift.1 + pad).clamp(0, w);
        if y0 >= y1 || x0 >= x1 {
            return Ok(());
        }
        let window = Rect {
            y0: y0 as usize,
            x0: x0 as usize,
            y1: y1 as usize,
            x1: x1 as usize,
        };
        let (bw, bh) = (window.width(), window.height());
        self.mask.clear();
        let mut any = false;
        for y in y0..y1 {
            for x in x0..x1 {
                let inside = support.contains(y - shift.0, x - shift.1);
                any |= inside;
                self.mask.push(inside);
            }
        }
        if !any {
            return Ok(());
        }
        self.phi.clear();
        self.phi.resize(bw * bh, 0.0);
        let mask = ArrayView2::from_shape((bh, bw), &self.mask[..])
            .map_err(|e| crate::Error::Config(format!("internal: warm-start window: {e}")))?;
        let phi = ArrayViewMut2::from_shape((bh, bw), &mut self.phi[..])
            .map_err(|e| crate::Error::Config(format!("internal: warm-start window: {e}")))?;
        signed_distance(mask, phi, &mut self.edt)?;
        // `phi` outside is the distance to the nearest object pixel minus 1/2.
        for (k, &d) in self.phi.iter().enumerate() {
            let zone = if !sure {
                if d + 0.5 > reach {
                    continue;
                }
                ZONE_UNSURE
            } else if d < 0.0 {
                ZONE_CORE
            } else if d + 0.5 <= margin {
                ZONE_MARGIN
            } else if d + 0.5 <= reach {
                ZONE_CLEAR
            } else {
                continue;
            };
            let (y, x) = (window.y0 + k / bw, window.x0 + k % bw);
            let z = &mut self.zone[y * self.width + x];
            *z = (*z).max(zone);
        }
        self.objects += usize::from(sure);
        Ok(())
    }
}
