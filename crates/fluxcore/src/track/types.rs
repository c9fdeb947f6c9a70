//! What the tracker reports (objects, trajectories, events) and its per-track state.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::history::Streamed;
use super::kalman::Kalman;
use super::region::SupportMap;
use super::stationary::Memory;
use crate::frame::Rect;

/// An object of one frame, as the tracker reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedObject {
    /// Persistent id (1-based).
    pub id: u64,
    /// Bounding box of its pixels; for a member of a group that shows less than
    /// [`TrackConfig::hidden_box_fraction`] of itself, its template's box at its predicted
    /// position.
    ///
    /// [`TrackConfig::hidden_box_fraction`]: super::TrackConfig::hidden_box_fraction
    pub bbox: Rect,
    /// Centroid `(x, y)` of its pixels.
    pub centroid: (f64, f64),
    /// Pixels.
    pub area: usize,
    /// Whether it is a member of a merged group this frame.
    pub in_group: bool,
    /// Whether it moves (its pixels are this frame's motion region) or stands still (its
    /// pixels are the mask held since it stopped; see [`TrackConfig::stationary`]).
    ///
    /// [`TrackConfig::stationary`]: super::TrackConfig::stationary
    pub state: TrackState,
}

/// Whether a tracked object moves or stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrackState {
    /// Seen in the motion regions of the frame (or coasting on its prediction).
    #[default]
    Moving,
    /// Stopped: no motion, but its appearance is still where it stopped.
    Stationary,
}

impl TrackState {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            TrackState::Moving => "moving",
            TrackState::Stationary => "stationary",
        }
    }
}

/// One frame of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Frame index.
    pub frame: u64,
    /// The object in that frame.
    pub object: TrackedObject,
}

/// A whole trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The object's id.
    pub id: u64,
    /// Frames in which it was seen, in order (frames it was occluded or missed are absent).
    pub observations: Vec<Observation>,
}

/// Kinds of tracking events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// A new object (its first frame).
    Appearance,
    /// An object lost for good before the end of the stream (its last frame).
    Disappearance,
    /// Objects joined into one region (the first frame of the group).
    Merge,
    /// Objects of a group are apart again (the first frame they are).
    Split,
    /// A moving object stopped and stands still (its first stationary frame).
    Stop,
    /// A stationary object moves again (its first moving frame after the stop).
    Start,
}

impl EventKind {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Appearance => "appearance",
            EventKind::Disappearance => "disappearance",
            EventKind::Merge => "merge",
            EventKind::Split => "split",
            EventKind::Stop => "stop",
            EventKind::Start => "start",
        }
    }
}

/// A tracking event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// Frame index.
    pub frame: u64,
    /// What happened.
    pub kind: EventKind,
    /// The objects involved, ascending.
    pub ids: Vec<u64>,
}

/// What [`ObjectTracker::finish`](super::ObjectTracker::finish) returns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackingSummary {
    /// Trajectories that passed the segment filter, by id.
    pub trajectories: Vec<Trajectory>,
    /// Events of those objects, in frame order.
    pub events: Vec<Event>,
    /// Ids dropped by the segment filter.
    pub pruned: Vec<u64>,
}

/// One track's state between frames.
#[derive(Debug, Clone)]
pub(super) struct Track {
    pub(super) id: u64,
    pub(super) kalman: Kalman,
    /// Mask when last seen on its own (projected for matching and as watershed marker).
    pub(super) template: SupportMap,
    pub(super) template_centroid: (f64, f64),
    /// This frame's pixels (empty when unseen).
    pub(super) support: SupportMap,
    /// Consecutive frames unseen.
    pub(super) missed: usize,
    /// Region index this frame (`usize::MAX` when none) and the previous frame's.
    pub(super) region: usize,
    pub(super) prev_region: usize,
    pub(super) prev_group: bool,
    pub(super) observations: Vec<Observation>,
    /// Masks of the recent frames it was seen alone in (for `finish`'s revision).
    pub(super) masks: VecDeque<(u64, SupportMap)>,
    /// The track whose region split to give birth to this one.
    pub(super) born_from: Option<u64>,
    /// Taken into an older track as one of its pieces; ends without an event.
    pub(super) absorbed: bool,
    /// What bounded history (`history.rs`) keeps apart for it.
    pub(super) streamed: Streamed,
    /// What the stationary stage remembers of it (see `stationary.rs`).
    pub(super) still: Memory,
}

impl Track {
    /// Shift `(dy, dx)` from the template to the predicted position.
    pub(super) fn shift(&self) -> (i64, i64) {
        shift_to(&self.kalman, self.template_centroid)
    }
}

/// Shift `(dy, dx)` from a mask with centroid `c0` to the filter's position.
pub(super) fn shift_to(k: &Kalman, c0: (f64, f64)) -> (i64, i64) {
    let (x, y) = k.position();
    ((y - c0.1).round() as i64, (x - c0.0).round() as i64)
}

/// Two different elements of `v`, mutably, in the order asked; `None` when `i == j` or
/// either is out of range.
pub(super) fn two_mut<T>(v: &mut [T], i: usize, j: usize) -> Option<(&mut T, &mut T)> {
    if i < j {
        let (l, r) = v.split_at_mut(j);
        Some((l.get_mut(i)?, r.get_mut(0)?))
    } else if j < i {
        let (l, r) = v.split_at_mut(i);
        Some((r.get_mut(0)?, l.get_mut(j)?))
    } else {
        None
    }
}
