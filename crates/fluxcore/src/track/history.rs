//! Bounded history for endless streams ([`ObjectTracker::with_keep_history`] off).
//!
//! By default the tracker keeps every track, event and graph node until
//! [`ObjectTracker::finish`], because the offline revision of `revise.rs` may still change
//! them. With bounded history each of those steps runs as soon as its inputs are final, the
//! results are handed out with the frame ([`ObjectTracker::ended`]) and dropped:
//!
//! 1. **Group births** (a track `b` born by a split of `a`'s region): the pair is revised
//!    once both have ended, or at the latest [`history_horizon`](ObjectTracker::history_horizon)
//!    frames after `b`'s birth with what is known then. Pairs touching one track are
//!    revised in the order `finish` would (by `b`'s id, a track's own birth first), so a
//!    pair waits for the earlier ones.
//! 2. **Ended tracks** are final once their own birth and those of all tracks born from
//!    them are decided: they go through the segment filter and out, kept or pruned. So an
//!    ended track leaves at most `history_horizon` frames after it ended.
//! 3. **Tracks open for very long** (an object standing for the rest of the stream) are
//!    handed out in pieces: once one holds `2 * piece` observations, where `piece` is the
//!    horizon plus `revise_window` plus one (no revision can reach further back), the
//!    segment filter is decided on what it has so far and the observations older than the
//!    last `piece` go out as a trajectory with its id (or, pruned, are dropped); the rest
//!    follow in later pieces and at its end.
//! 4. **Events** go out once every object they name is decided, without the pruned ones,
//!    as `finish` would filter them.
//! 5. **The correspondence graph** keeps the last `history_horizon` to `2 * history_horizon`
//!    frames.
//!
//! A stream whose pairs are all decided after both ended (no track lives longer than the
//! horizon after a split, none is handed out in pieces) gives exactly the trajectories,
//! events and pruned ids of the default mode, split between the frames and `finish`.

use super::revise::{event_stands, into_trajectory};
use super::types::{two_mut, Observation, Track, Trajectory};
use super::ObjectTracker;

/// What bounded history keeps apart for one track.
#[derive(Debug, Clone, Default)]
pub(super) struct Streamed {
    /// Frames a group-birth revision gave the track while it was still open (all before its
    /// first observation); kept out of `observations`, which the online association reads.
    pub(super) head: Vec<Observation>,
    /// The segment filter's verdict, decided early for a track handed out in pieces.
    pub(super) kept: Option<bool>,
}

/// Where an open track is: `(ended, index)` into the live or the ended tracks.
type Slot = (bool, usize);

/// Scratch of the per-frame pass (kept between frames so nothing is allocated per frame).
#[derive(Debug, Clone, Default)]
pub(super) struct HistoryScratch {
    /// Tracks whose birth is undecided: `(id, slot)`.
    births: Vec<(u64, Slot)>,
    /// Parents a pending birth waits on (later siblings must wait too).
    blocked: Vec<u64>,
}

/// How much a tracker holds (the measures of its memory).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Retained {
    /// Tracks being followed.
    pub open_tracks: usize,
    /// Tracks that ended and wait for their revision or for `finish`.
    pub ended_tracks: usize,
    /// Observations held by all of them.
    pub observations: usize,
    /// Stored masks held by all of them (for the revision).
    pub masks: usize,
    /// Events not yet handed out.
    pub events: usize,
    /// Nodes of the correspondence graph.
    pub graph_nodes: usize,
}

fn find(live: &[Track], ended: &[Track], id: u64) -> Option<Slot> {
    if let Some(i) = live.iter().position(|t| t.id == id) {
        return Some((false, i));
    }
    ended.iter().position(|t| t.id == id).map(|i| (true, i))
}

fn get<'a>(live: &'a [Track], ended: &'a [Track], s: Slot) -> &'a Track {
    if s.0 {
        &ended[s.1]
    } else {
        &live[s.1]
    }
}

fn get_mut<'a>(live: &'a mut [Track], ended: &'a mut [Track], s: Slot) -> Option<&'a mut Track> {
    if s.0 {
        ended.get_mut(s.1)
    } else {
        live.get_mut(s.1)
    }
}

/// Two different tracks, mutably.
fn pair_mut<'a>(
    live: &'a mut [Track],
    ended: &'a mut [Track],
    a: Slot,
    b: Slot,
) -> Option<(&'a mut Track, &'a mut Track)> {
    match (a.0, b.0) {
        (false, false) => two_mut(live, a.1, b.1),
        (true, true) => two_mut(ended, a.1, b.1),
        (false, true) => Some((live.get_mut(a.1)?, ended.get_mut(b.1)?)),
        (true, false) => Some((ended.get_mut(a.1)?, live.get_mut(b.1)?)),
    }
}

/// Moves a track's `head` in front of its observations.
pub(super) fn merge_head(t: &mut Track) {
    if !t.streamed.head.is_empty() {
        let mut obs = std::mem::take(&mut t.streamed.head);
        obs.append(&mut t.observations);
        t.observations = obs;
    }
}

impl ObjectTracker {
    /// With bounded history: frames after a group birth by which its revision is decided,
    /// and after its end by which an ended track is handed out (`revise_window + max_coast +
    /// max(min_duration, 10) + 1`).
    pub fn history_horizon(&self) -> u64 {
        let c = self.cfg;
        (c.revise_window + c.max_coast + c.min_duration.max(10) + 1) as u64
    }

    /// Observations a piece of a long open track holds (see the module docs).
    fn piece(&self) -> usize {
        self.history_horizon() as usize + self.cfg.revise_window + 1
    }

    /// How much the tracker holds now.
    pub fn retained(&self) -> Retained {
        let all = || self.tracks.iter().chain(&self.finished);
        Retained {
            open_tracks: self.tracks.len(),
            ended_tracks: self.finished.len(),
            observations: all()
                .map(|t| t.observations.len() + t.streamed.head.len())
                .sum(),
            masks: all().map(|t| t.masks.len()).sum(),
            events: self.events.len(),
            graph_nodes: self.graph.nodes().len(),
        }
    }

    /// The bounded-history pass after frame `frame` (module docs, steps 1–5).
    pub(super) fn release(&mut self, frame: u64) {
        self.ended.trajectories.clear();
        self.ended.events.clear();
        self.ended.pruned.clear();
        if self.keep_history {
            return;
        }
        let mut live = std::mem::take(&mut self.tracks);
        let mut ended = std::mem::take(&mut self.finished);
        let mut scratch = std::mem::take(&mut self.history);
        self.decide_births(frame, &mut live, &mut ended, &mut scratch);
        self.hand_out_pieces(&mut live);
        self.finalize_ended(&live, &mut ended);
        self.release_events(&live, &ended);
        self.tracks = live;
        self.finished = ended;
        self.history = scratch;
        let h = self.history_horizon();
        if self
            .graph
            .nodes()
            .first()
            .is_some_and(|n| n.frame + 2 * h <= frame)
        {
            let gone = self.graph.forget_before(frame + 1 - h);
            for n in &mut self.prev_nodes {
                *n -= gone;
            }
        }
        self.ended.trajectories.sort_by_key(|t| t.id);
        self.ended.pruned.sort_unstable();
        self.ended.events.sort_by_key(|e| e.frame);
    }

    /// Step 1: revises the group births that are due, in id order.
    fn decide_births(
        &mut self,
        frame: u64,
        live: &mut [Track],
        ended: &mut [Track],
        scratch: &mut HistoryScratch,
    ) {
        scratch.births.clear();
        scratch.blocked.clear();
        for (k, t) in live.iter().enumerate() {
            if t.born_from.is_some() {
                scratch.births.push((t.id, (false, k)));
            }
        }
        for (k, t) in ended.iter().enumerate() {
            if t.born_from.is_some() {
                scratch.births.push((t.id, (true, k)));
            }
        }
        scratch.births.sort_unstable_by_key(|b| b.0);
        let horizon = self.history_horizon();
        for &(_, sb) in &scratch.births {
            let b = get(live, ended, sb);
            let Some(id_a) = b.born_from else {
                continue;
            };
            let Some(sa) = find(live, ended, id_a) else {
                // Not there (a parent stays until its children's births are decided, so
                // never): as at `finish`, nothing to revise.
                if let Some(b) = get_mut(live, ended, sb) {
                    b.born_from = None;
                }
                continue;
            };
            let a = get(live, ended, sa);
            let born = b.observations.first().map(|o| o.frame);
            let due = (sa.0 && sb.0) || born.is_some_and(|s| frame >= s + horizon);
            let waits = a.born_from.is_some() || scratch.blocked.contains(&id_a);
            if self.cfg.revise_window > 0 && (!due || waits) {
                scratch.blocked.push(id_a);
                continue;
            }
            let Some((a, b)) = pair_mut(live, ended, sa, sb) else {
                // Born from itself (never made by the association): nothing to revise.
                if let Some(b) = get_mut(live, ended, sb) {
                    b.born_from = None;
                }
                continue;
            };
            if self.cfg.revise_window > 0 {
                self.revise_pair(a, b, !sb.0);
            }
            b.born_from = None;
        }
    }

    /// Step 3: hands out the old observations of tracks open for very long.
    fn hand_out_pieces(&mut self, live: &mut [Track]) {
        let piece = self.piece();
        for t in live.iter_mut() {
            if t.observations.len() < 2 * piece || t.born_from.is_some() {
                continue;
            }
            merge_head(t);
            let kept = match t.streamed.kept {
                Some(k) => k,
                None => {
                    let k = self.keeps(&t.observations);
                    t.streamed.kept = Some(k);
                    if !k {
                        self.ended.pruned.push(t.id);
                        self.forget_id(t.id);
                    }
                    k
                }
            };
            let cut = t.observations.len() - piece;
            if kept {
                self.ended.trajectories.push(Trajectory {
                    id: t.id,
                    observations: t.observations.drain(..cut).collect(),
                });
            } else {
                t.observations.drain(..cut);
            }
        }
    }

    /// Step 2: ended tracks whose revisions are all decided go through the segment filter
    /// and out.
    fn finalize_ended(&mut self, live: &[Track], ended: &mut Vec<Track>) {
        let mut k = 0;
        while k < ended.len() {
            let t = &ended[k];
            let id = t.id;
            let parent_of_pending = live
                .iter()
                .chain(ended.iter())
                .any(|u| u.born_from == Some(id));
            if t.born_from.is_some() || parent_of_pending {
                k += 1;
                continue;
            }
            let mut t = ended.swap_remove(k);
            merge_head(&mut t);
            if self.kept(&t) {
                self.ended.trajectories.push(into_trajectory(t));
            } else if t.streamed.kept.is_none() {
                self.ended.pruned.push(id);
                self.forget_id(id);
            }
        }
    }

    /// Removes a pruned id from the events not yet handed out.
    fn forget_id(&mut self, id: u64) {
        for e in &mut self.events {
            e.ids.retain(|&i| i != id);
        }
    }

    /// Step 4: the events whose objects are all decided go out (those that still say
    /// something once the pruned ids are gone).
    fn release_events(&mut self, live: &[Track], ended: &[Track]) {
        let open = |id: u64| live.iter().chain(ended).find(|t| t.id == id);
        let mut k = 0;
        while k < self.events.len() {
            let e = &mut self.events[k];
            e.ids
                .retain(|&id| open(id).is_none_or(|t| t.streamed.kept != Some(false)));
            let decided = e
                .ids
                .iter()
                .all(|&id| open(id).is_none_or(|t| t.streamed.kept == Some(true)));
            if !decided {
                k += 1;
                continue;
            }
            let e = self.events.remove(k);
            if event_stands(&e) {
                self.ended.events.push(e);
            }
        }
    }
}
