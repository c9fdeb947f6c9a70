//! The tracker's parameters and their ranges.

use serde::{Deserialize, Serialize};

use super::distance::DistanceParams;
use crate::error::{Error, Result};

/// Parameters of the tracker; the defaults suit people and vehicles at 320x240 and 30 fps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackConfig {
    /// `D_MOD` support stage: least overlap of the support maps, as a fraction of the
    /// smaller one.
    pub min_support_overlap: f32,
    /// `D_MOD` box stage: largest gap between the boxes, pixels.
    pub box_margin: usize,
    /// `D_MOD` centroid stage: largest distance between the prediction and a region's
    /// centroid, pixels.
    pub gate: f32,
    /// Kalman process noise: standard deviation of the acceleration, pixels per frame^2.
    pub accel_sigma: f64,
    /// Standard deviation of a position measured on an object seen on its own, pixels.
    pub measurement_sigma: f64,
    /// Standard deviation of a position measured on a member of a merged group, pixels:
    /// larger, since the member's visible part moves with the occlusion.
    pub group_measurement_sigma: f64,
    /// Standard deviation of a new track's velocity, pixels per frame.
    pub initial_velocity_sigma: f64,
    /// Resolve merged groups by Kalman prediction + watershed (Alg. 4); off, every member
    /// of a group is reported with the group's pixels (an ablation).
    pub cluster_analysis: bool,
    /// A group member whose watershed share is less than this fraction of its own area is
    /// occluded: not reported, its filter coasts.
    pub min_member_fraction: f32,
    /// A group member whose visible part is less than this fraction of its template's area
    /// is reported with its template's box at its predicted position rather than the box
    /// of its visible part (a walker behind another shows only a head or a side, but is
    /// there whole); 0 reports the visible part always, as the paper.
    pub hidden_box_fraction: f32,
    /// A region no track claims joins a track instead of starting one when it is smaller
    /// than this fraction of the track's area and mostly inside its prediction (an object
    /// that fell apart into pieces).
    pub max_fragment_fraction: f32,
    /// A track seen in fewer frames that meets an older (or larger) track in one region, and
    /// is less than `2 * max_fragment_fraction` of its size, is taken as a piece of it (an
    /// object that entered in parts) and absorbed instead of grouped.
    pub fragment_age: usize,
    /// Absorb a track seen in fewer than `fragment_age` frames that meets an older one in
    /// one region whatever its size (our addition; `false` in the paper preset, where only
    /// tracks under `2 * max_fragment_fraction` of the older one's area are absorbed): the
    /// front and rear of a vehicle seen apart for its first frames are as large as each
    /// other.
    pub absorb_any_size: bool,
    /// Join the regions of `FGR` that are pieces of one object into one region before
    /// association (our addition; `false` in the paper preset): a vehicle whose uniform
    /// interior shows no motion (the flux tensor's aperture problem) falls apart into its
    /// front and rear, a person whose torso has no IR contrast into head and legs. Two
    /// regions facing each other across a gap are joined when the bridge between them is
    /// not background (see `join_bridge_fraction`, `join_contrast_sigmas`) and they do not
    /// continue two distinct tracks seen for `fragment_age` frames (a split, or two objects);
    /// touching pieces (closer than `join_min_gap`) are joined when both continue the same
    /// track seen for `fragment_age` frames (a vehicle's cab and body).
    pub join_fragments: bool,
    /// Narrowest gap, pixels, between two regions that `join_fragments` joins: closer parts
    /// are left as the segmentation cut them (a shape split's separator is 1–2 pixels).
    pub join_min_gap: usize,
    /// Widest gap between two regions that `join_fragments` joins, as a multiple of their
    /// extent across it (the height of two regions side by side, the width of two regions
    /// one above the other): relative to the objects, so it holds at every frame size.
    pub join_max_gap: f32,
    /// Least fraction of the unlabelled pixels of the bridge between two regions that
    /// must differ from the background around them for `join_fragments` to join them.
    pub join_bridge_fraction: f32,
    /// A bridge pixel differs from the background when its IR or a colour channel is more
    /// than this many robust standard deviations (1.4826 MAD of the band around the two
    /// regions, at least one grey level) from the band's median.
    pub join_contrast_sigmas: f32,
    /// Two tracks seen for `fragment_age` frames whose regions `join_fragments` would join
    /// are pieces of one object tracked apart (and the younger is absorbed) only when their
    /// Kalman velocities differ by at most this fraction of the faster one's speed (at
    /// least one pixel per frame), and neither has stood (with `stationary`); otherwise
    /// they are two objects, or a split.
    pub join_velocity_tolerance: f32,
    /// Frames a track may go unseen (coasting on its prediction) before it ends.
    pub max_coast: usize,
    /// Frames of masks each track keeps so that `finish` can revise a group that appeared
    /// as one region (see [`ObjectTracker::finish`](super::ObjectTracker::finish)); 0 turns the revision off.
    pub revise_window: usize,
    /// `finish` revises a track's frames before a split into it and a new track only when
    /// its area there was at least this many times the larger of the two after the split.
    pub group_area_ratio: f32,
    /// Segment filter: tracks seen in fewer frames are dropped by `finish`.
    pub min_duration: usize,
    /// Segment filter: tracks whose centroid never moves this far (pixels) from where it
    /// started are dropped by `finish` (flicker of static clutter).
    pub min_displacement: f32,
    /// Segment filter: tracks whose mean area is smaller (pixels) are dropped by `finish`.
    pub min_mean_area: f32,
    /// Keep objects that stop (beyond the paper): a track that was seen moving and finds no
    /// region while its appearance moves at most `stationary_max_speed` stays where it stopped, in
    /// state [`TrackState::Stationary`](super::TrackState::Stationary), with the mask of
    /// its appearance there, for as long as a slow background model of the IR (updated
    /// outside objects at `background_rate`) says it is still there; it continues the
    /// same track when it moves again (events `stop` and `start`). Off (the paper, and
    /// `preset = "paper"`), such a track coasts `max_coast` frames and ends.
    pub stationary: bool,
    /// Largest speed (pixels per frame) of the appearance of a track that finds no region,
    /// measured over two frames, at which it is taken to have stopped.
    pub stationary_max_speed: f64,
    /// A stopped track stays while its contrast over the background keeps at least this
    /// fraction of its contrast at the stop, in `(0, 1]`.
    pub stationary_keep: f32,
    /// Rate of the background model's running mean per frame, in `(0, 1]` (the first
    /// frames are averaged faster).
    pub background_rate: f32,
}

impl Default for TrackConfig {
    fn default() -> Self {
        TrackConfig {
            min_support_overlap: 0.1,
            box_margin: 4,
            gate: 25.0,
            accel_sigma: 0.15,
            measurement_sigma: 1.0,
            group_measurement_sigma: 6.0,
            initial_velocity_sigma: 2.0,
            cluster_analysis: true,
            min_member_fraction: 0.15,
            hidden_box_fraction: 0.5,
            max_fragment_fraction: 0.35,
            fragment_age: 5,
            absorb_any_size: true,
            join_fragments: true,
            join_min_gap: 3,
            join_max_gap: 2.0,
            join_bridge_fraction: 0.5,
            join_contrast_sigmas: 3.0,
            join_velocity_tolerance: 0.2,
            max_coast: 15,
            revise_window: 300,
            group_area_ratio: 1.4,
            min_duration: 8,
            min_displacement: 3.0,
            min_mean_area: 30.0,
            stationary: true,
            stationary_max_speed: 0.3,
            stationary_keep: 0.5,
            background_rate: 0.02,
        }
    }
}

impl TrackConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        let unit = [
            ("min_support_overlap", self.min_support_overlap),
            ("min_member_fraction", self.min_member_fraction),
            ("hidden_box_fraction", self.hidden_box_fraction),
            ("max_fragment_fraction", self.max_fragment_fraction),
            ("join_bridge_fraction", self.join_bridge_fraction),
        ];
        for (name, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::Config(format!("{name} must be in [0, 1], got {v}")));
            }
        }
        let nonneg = [
            ("gate", f64::from(self.gate)),
            ("accel_sigma", self.accel_sigma),
            ("initial_velocity_sigma", self.initial_velocity_sigma),
            ("min_displacement", f64::from(self.min_displacement)),
            ("min_mean_area", f64::from(self.min_mean_area)),
            ("group_area_ratio", f64::from(self.group_area_ratio)),
            ("join_max_gap", f64::from(self.join_max_gap)),
            ("join_contrast_sigmas", f64::from(self.join_contrast_sigmas)),
            (
                "join_velocity_tolerance",
                f64::from(self.join_velocity_tolerance),
            ),
        ];
        for (name, v) in nonneg {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::Config(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        for (name, v) in [
            ("measurement_sigma", self.measurement_sigma),
            ("group_measurement_sigma", self.group_measurement_sigma),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(Error::Config(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        for (name, v) in [
            ("stationary_keep", self.stationary_keep),
            ("background_rate", self.background_rate),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err(Error::Config(format!("{name} must be in (0, 1], got {v}")));
            }
        }
        if !self.stationary_max_speed.is_finite() || self.stationary_max_speed < 0.0 {
            return Err(Error::Config(format!(
                "stationary_max_speed must be finite and >= 0, got {}",
                self.stationary_max_speed
            )));
        }
        if self.revise_window > 100_000 {
            return Err(Error::Config(format!(
                "revise_window must be at most 100000 frames, got {}",
                self.revise_window
            )));
        }
        for (name, v, max) in [
            ("box_margin", self.box_margin, 1000),
            ("max_coast", self.max_coast, 100_000),
            ("min_duration", self.min_duration, 100_000),
            ("fragment_age", self.fragment_age, 100_000),
            ("join_min_gap", self.join_min_gap, 100_000),
        ] {
            if v > max {
                return Err(Error::Config(format!(
                    "{name} must be at most {max}, got {v}"
                )));
            }
        }
        Ok(())
    }

    /// The frame rate the frame-counted and per-frame values are given for (the defaults,
    /// presets and config files alike): 30 frames per second.
    pub const REFERENCE_FPS: f64 = 30.0;

    /// These settings, given for [`REFERENCE_FPS`](Self::REFERENCE_FPS), for a video of
    /// `fps` frames per second, so that they keep their meaning in seconds and pixels per
    /// second. With `k = fps / 30`:
    ///
    /// - durations in frames (`max_coast`, `revise_window`, `min_duration`,
    ///   `fragment_age`) are multiplied by `k` and rounded (a nonzero one stays at least 1;
    ///   0 stays 0, so a revision turned off stays off);
    /// - speeds in pixels per frame (`initial_velocity_sigma`, `stationary_max_speed`) are
    ///   divided by `k`, the acceleration `accel_sigma` (pixels per frame²) by `k²`;
    /// - the background model's rate per frame keeps its time constant:
    ///   `1 - (1 - rate)^(1/k)`;
    /// - the centroid `gate` widens by `1/k` below 30 fps (an object moves further between
    ///   two frames than the prediction can follow) and is kept above (the centroid's
    ///   jitter from the segmentation, not the motion, then sets it).
    ///
    /// Pixel sizes, fractions and Kalman measurement noise do not depend on time and are
    /// kept. At 30 fps (or for a `fps` that is not finite and positive) the settings are
    /// returned unchanged, bit for bit.
    pub fn for_frame_rate(&self, fps: f64) -> Self {
        let k = fps / Self::REFERENCE_FPS;
        if k == 1.0 || !k.is_finite() || k <= 0.0 {
            return *self;
        }
        let frames = |n: usize| -> usize {
            if n == 0 {
                0
            } else {
                ((n as f64 * k).round() as usize).clamp(1, 100_000)
            }
        };
        TrackConfig {
            max_coast: frames(self.max_coast),
            revise_window: frames(self.revise_window),
            min_duration: frames(self.min_duration),
            fragment_age: frames(self.fragment_age),
            initial_velocity_sigma: self.initial_velocity_sigma / k,
            stationary_max_speed: self.stationary_max_speed / k,
            accel_sigma: self.accel_sigma / (k * k),
            background_rate: rate_for_frame_rate(self.background_rate, k),
            gate: if k < 1.0 {
                (f64::from(self.gate) / k) as f32
            } else {
                self.gate
            },
            ..*self
        }
    }

    /// The paper's tracker (Section VI), as first implemented here: the additions after the
    /// paper (`join_fragments`, `absorb_any_size`, `stationary`) turned off.
    pub fn paper() -> Self {
        TrackConfig {
            join_fragments: false,
            absorb_any_size: false,
            stationary: false,
            hidden_box_fraction: 0.0,
            ..TrackConfig::default()
        }
    }

    pub(super) fn distance_params(&self) -> DistanceParams {
        DistanceParams {
            min_support_overlap: self.min_support_overlap,
            box_margin: self.box_margin,
            gate: self.gate,
        }
    }
}

/// A running mean's rate per frame at 30 fps, for frames `k` times as frequent: the same
/// decay per second, `1 - (1 - rate)^(1/k)`, in `(0, 1]`.
pub(crate) fn rate_for_frame_rate(rate: f32, k: f64) -> f32 {
    let r = 1.0 - (1.0 - f64::from(rate)).powf(1.0 / k);
    (r as f32).clamp(f32::MIN_POSITIVE, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rate_scaling_keeps_seconds_and_is_the_identity_at_30_fps(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let d = TrackConfig::default();
        assert_eq!(d.for_frame_rate(30.0), d);
        assert_eq!(d.for_frame_rate(f64::NAN), d);
        let fast = d.for_frame_rate(60.0);
        assert_eq!(
            (
                fast.max_coast,
                fast.revise_window,
                fast.min_duration,
                fast.fragment_age
            ),
            (30, 600, 16, 10)
        );
        assert!((fast.stationary_max_speed - 0.15).abs() < 1e-12);
        assert!((fast.accel_sigma - 0.15 / 4.0).abs() < 1e-12);
        assert_eq!(fast.gate, d.gate);
        // Two frames at 60 fps decay the background as one frame at 30 fps.
        let r = f64::from(fast.background_rate);
        assert!(((1.0 - r) * (1.0 - r) - 0.98).abs() < 1e-6, "{r}");
        let slow = d.for_frame_rate(10.0);
        assert_eq!(
            (slow.max_coast, slow.min_duration, slow.fragment_age),
            (5, 3, 2)
        );
        assert!((slow.gate - 75.0).abs() < 1e-4);
        slow.validate()?;
        // A revision turned off stays off; a nonzero duration never becomes 0.
        let off = TrackConfig {
            revise_window: 0,
            max_coast: 1,
            ..d
        }
        .for_frame_rate(5.0);
        assert_eq!((off.revise_window, off.max_coast), (0, 1));
        Ok(())
    }
}
