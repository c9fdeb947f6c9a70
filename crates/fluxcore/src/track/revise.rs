//! The offline part of the tracker, at [`ObjectTracker::finish`]: the backward pass that
//! re-reads a group that appeared as one region, and the trajectory segment filter. With
//! bounded history (`history.rs`) the same steps run on each pair and track as soon as
//! they are final.

use std::collections::HashMap;

use super::cluster::{cut_cluster, Projection};
use super::kalman::Kalman;
use super::region::{Region, SupportMap};
use super::types::{
    shift_to, two_mut, Event, EventKind, Observation, Track, TrackState, TrackedObject,
    TrackingSummary, Trajectory,
};
use super::ObjectTracker;

/// A track `b` born at frame `s` by a split of track `a`'s region, whose earlier frames
/// are to be re-read as a group of both.
struct GroupBirth {
    /// `b`'s id.
    id_b: u64,
    s: u64,
    /// The first frames of each after the split.
    after_a: Vec<Observation>,
    after_b: Vec<Observation>,
    /// Their masks at the split, and the masks' centroids.
    ta: SupportMap,
    tb: SupportMap,
    ca: (f64, f64),
    cb: (f64, f64),
}

/// What the backward pass found, latest frame first: `a`'s revised objects and `b`'s new
/// observations.
#[derive(Default)]
struct BackwardCut {
    revised: Vec<(u64, TrackedObject)>,
    added: Vec<Observation>,
    /// Frames whose region of `a` was `b` alone: they move to `b`.
    moved: Vec<u64>,
}

/// The middle value (the upper one of an even count), 0 for none.
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(0.0)
}

/// `t`'s mask of the first stored frame at or after `from`.
fn template(t: &Track, from: u64) -> Option<SupportMap> {
    t.masks
        .iter()
        .find(|(f, _)| *f >= from)
        .map(|(_, m)| m.clone())
}

impl ObjectTracker {
    /// The first revision of [`ObjectTracker::finish`]: groups that appeared as one region.
    pub(super) fn revise_group_births(&mut self, all: &mut [Track]) {
        if self.cfg.revise_window == 0 {
            return;
        }
        let index: HashMap<u64, usize> = all.iter().enumerate().map(|(i, t)| (t.id, i)).collect();
        for b in 0..all.len() {
            let Some(&a) = all[b].born_from.and_then(|id| index.get(&id)) else {
                continue;
            };
            let Some((ta, tb)) = two_mut(all, a, b) else {
                continue;
            };
            self.revise_pair(ta, tb, false);
        }
    }

    /// The revision of one pair: `b`, born by a split of `a`'s region, takes the frames of
    /// `a`'s group before the split when [`group_birth`](Self::group_birth) says it was one.
    /// `b_open`: `b` is still being tracked, so the frames it gains are kept apart
    /// (`Streamed::head`) instead of changing what the online association reads.
    pub(super) fn revise_pair(&mut self, a: &mut Track, b: &mut Track, b_open: bool) {
        let Some(birth) = self.group_birth(a, b) else {
            return;
        };
        let cut = self.cut_backwards(a, &birth);
        self.apply_revision(a, b, &birth, cut, b_open);
    }

    /// Whether track `b` was born by a split of a group (`a`'s region) that entered as one
    /// region.
    fn group_birth(&self, a: &Track, b: &Track) -> Option<GroupBirth> {
        let c = self.cfg;
        let probe = c.min_duration.clamp(2, 10);
        if b.born_from != Some(a.id) {
            return None;
        }
        let s = b.observations.first().map(|o| o.frame)?;
        let after_a: Vec<Observation> = a
            .observations
            .iter()
            .filter(|o| o.frame >= s)
            .take(probe)
            .copied()
            .collect();
        let after_b: Vec<Observation> = b.observations.iter().take(probe).copied().collect();
        let lives = |t: &Track| t.observations.iter().filter(|o| o.frame >= s).count();
        if a.id == b.id
            || after_a.len() < 2
            || after_b.len() < 2
            || lives(a) < c.min_duration
            || lives(b) < c.min_duration
        {
            return None;
        }
        let before: Vec<f64> = a
            .observations
            .iter()
            .rev()
            .filter(|o| o.frame < s)
            .take(probe)
            .map(|o| o.object.area as f64)
            .collect();
        let larger = median(after_a.iter().map(|o| o.object.area as f64).collect()).max(median(
            after_b.iter().map(|o| o.object.area as f64).collect(),
        ));
        if before.is_empty() || median(before) < f64::from(c.group_area_ratio) * larger {
            return None;
        }
        let (Some(ta), Some(tb)) = (template(a, s), template(b, s)) else {
            return None;
        };
        let (Some(ca), Some(cb)) = (ta.centroid(), tb.centroid()) else {
            return None;
        };
        Some(GroupBirth {
            id_b: b.id,
            s,
            after_a,
            after_b,
            ta,
            tb,
            ca,
            cb,
        })
    }

    /// A reverse-time filter: starts at the split with the velocity after it, negated.
    fn backward_filter(&self, obs: &[Observation], at: (f64, f64)) -> Kalman {
        let c = self.cfg;
        let (first, last) = (obs[0], obs[obs.len() - 1]);
        let dt = (last.frame - first.frame).max(1) as f64;
        let v = (
            (last.object.centroid.0 - first.object.centroid.0) / dt,
            (last.object.centroid.1 - first.object.centroid.1) / dt,
        );
        Kalman::new(at, (-v.0, -v.1), c.measurement_sigma, 0.5, c.accel_sigma)
    }

    /// Going backwards from the split over `a`'s stored masks (consecutive frames seen
    /// alone), cuts each between the two reverse-time predictions; stops at the first frame
    /// where either member gets no pixels.
    fn cut_backwards(&mut self, a: &Track, birth: &GroupBirth) -> BackwardCut {
        let c = self.cfg;
        let mut ka = self.backward_filter(&birth.after_a, birth.after_a[0].object.centroid);
        let mut kb = self.backward_filter(&birth.after_b, birth.after_b[0].object.centroid);
        let mut expected = birth.s;
        let mut out = BackwardCut::default();
        let masks: Vec<(u64, SupportMap)> = a
            .masks
            .iter()
            .rev()
            .filter(|(f, _)| *f < birth.s)
            .cloned()
            .collect();
        let observed: HashMap<u64, TrackedObject> =
            a.observations.iter().map(|o| (o.frame, o.object)).collect();
        let mut region = Region::default();
        let mut elevation: Vec<u8> = Vec::new();
        let mut apart = 0usize;
        for (f, mask) in masks {
            if f + 1 != expected || observed.get(&f).is_none_or(|o| o.in_group) {
                break;
            }
            expected = f;
            // Missed frames on the way back are predicted over.
            ka.predict();
            kb.predict();
            let members = [
                Projection {
                    template: &birth.ta,
                    shift: shift_to(&ka, birth.ca),
                },
                Projection {
                    template: &birth.tb,
                    shift: shift_to(&kb, birth.cb),
                },
            ];
            region.bbox = mask.rect;
            region.area = mask.area;
            region.support = mask;
            elevation.clear();
            elevation.resize(region.bbox.area(), 0);
            let parts = self.cut_in_two(&region, &members, &elevation);
            let centroids = parts
                .as_ref()
                .and_then(|p| p[0].centroid().zip(p[1].centroid()));
            let (Some(parts), Some((ma, mb))) = (parts, centroids) else {
                // A group seen apart for fewer frames than make a track (its members
                // touched again afterwards) was one before them: the pass goes on over the
                // predictions.
                apart += 1;
                if apart >= c.min_duration {
                    break;
                }
                // The member alone there is the one predicted nearer.
                let near = |k: &Kalman, at: (f64, f64)| {
                    let p = k.position();
                    (p.0 - at.0).powi(2) + (p.1 - at.1).powi(2)
                };
                let alone = region.support.centroid().zip(observed.get(&f));
                if let Some((at, &object)) = alone.filter(|(at, _)| near(&kb, *at) < near(&ka, *at))
                {
                    kb.update(at, c.measurement_sigma);
                    out.moved.push(f);
                    out.added.push(Observation {
                        frame: f,
                        object: TrackedObject {
                            id: birth.id_b,
                            ..object
                        },
                    });
                }
                continue;
            };
            apart = 0;
            ka.update(ma, c.group_measurement_sigma);
            kb.update(mb, c.group_measurement_sigma);
            let object = |id: u64, p: &SupportMap, centroid: (f64, f64)| TrackedObject {
                id,
                bbox: p.rect,
                centroid,
                area: p.area,
                in_group: true,
                state: TrackState::Moving,
            };
            out.revised.push((f, object(a.id, &parts[0], ma)));
            out.added.push(Observation {
                frame: f,
                object: object(birth.id_b, &parts[1], mb),
            });
        }
        out
    }

    /// The two members' parts of `region` on flat ground; `None` when either gets none.
    fn cut_in_two(
        &mut self,
        region: &Region,
        members: &[Projection<'_>; 2],
        elevation: &[u8],
    ) -> Option<[SupportMap; 2]> {
        let counts = cut_cluster(
            region,
            members,
            elevation,
            self.cfg.min_member_fraction,
            &mut self.cluster,
            &mut self.cut,
        );
        if counts.contains(&0) {
            return None;
        }
        let rect = region.bbox;
        let mut parts = [SupportMap::default(), SupportMap::default()];
        for (m, part) in parts.iter_mut().enumerate() {
            part.fill_from_cut(rect, &self.cut, m as u32 + 1);
        }
        Some(parts)
    }

    /// Gives `b` the frames the backward pass found and `a` its share of them; moves `b`'s
    /// appearance to the start of the group and records the split.
    fn apply_revision(
        &mut self,
        a: &mut Track,
        b: &mut Track,
        birth: &GroupBirth,
        cut: BackwardCut,
        b_open: bool,
    ) {
        let BackwardCut {
            revised,
            mut added,
            moved,
        } = cut;
        let Some(start) = added.last().map(|o| o.frame) else {
            return;
        };
        a.observations.retain(|o| !moved.contains(&o.frame));
        let revised: HashMap<u64, TrackedObject> = revised.into_iter().collect();
        for o in &mut a.observations {
            if let Some(r) = revised.get(&o.frame) {
                o.object = *r;
            }
        }
        let (id_a, id_b) = (a.id, b.id);
        added.reverse();
        if b_open {
            added.append(&mut b.streamed.head);
            b.streamed.head = added;
        } else {
            added.append(&mut b.observations);
            b.observations = added;
        }
        b.born_from = None;
        for e in &mut self.events {
            if e.kind == EventKind::Appearance && e.ids == [id_b] {
                e.frame = start;
            }
        }
        self.events.push(Event {
            frame: birth.s,
            kind: EventKind::Split,
            ids: vec![id_a.min(id_b), id_a.max(id_b)],
        });
    }

    /// The second revision of [`ObjectTracker::finish`]: the trajectory segment filter,
    /// and the events of the tracks it keeps.
    pub(super) fn segment_filter(&mut self, all: Vec<Track>) -> TrackingSummary {
        let mut trajectories = Vec::new();
        let mut pruned = Vec::new();
        for t in all {
            if self.kept(&t) {
                trajectories.push(into_trajectory(t));
            } else if t.streamed.kept.is_none() {
                // (Decided earlier, with bounded history: its id was handed out then.)
                pruned.push(t.id);
            }
        }
        let mut events = Vec::new();
        filter_events(std::mem::take(&mut self.events), &pruned, &mut events);
        events.sort_by_key(|e| e.frame);
        TrackingSummary {
            trajectories,
            events,
            pruned,
        }
    }

    /// Whether the segment filter keeps track `t`: as bounded history decided when it
    /// handed out its first piece, else by its observations ([`keeps`](Self::keeps)).
    pub(super) fn kept(&self, t: &Track) -> bool {
        t.streamed
            .kept
            .unwrap_or_else(|| self.keeps(&t.observations))
    }

    /// Whether the segment filter keeps a track seen in `obs`: at least `min_duration`
    /// frames, moving at least `min_displacement` from where it started, at least
    /// `min_mean_area` pixels on average.
    pub(super) fn keeps(&self, obs: &[Observation]) -> bool {
        let c = self.cfg;
        let Some(first) = obs.first() else {
            return false;
        };
        let (x0, y0) = first.object.centroid;
        let displacement = obs
            .iter()
            .map(|o| {
                let (x, y) = o.object.centroid;
                ((x - x0).powi(2) + (y - y0).powi(2)).sqrt()
            })
            .fold(0.0f64, f64::max);
        let mean_area = obs.iter().map(|o| o.object.area as f64).sum::<f64>() / obs.len() as f64;
        obs.len() >= c.min_duration
            && displacement >= f64::from(c.min_displacement)
            && mean_area >= f64::from(c.min_mean_area)
    }
}

/// A kept track's trajectory, in frame order.
pub(super) fn into_trajectory(t: Track) -> Trajectory {
    let mut observations = t.observations;
    observations.sort_by_key(|o| o.frame);
    Trajectory {
        id: t.id,
        observations,
    }
}

/// Appends to `out` the events of `events` without the `pruned` ids (sorted), keeping a merge
/// or split only while it still joins two objects and any other event while it names one.
fn filter_events(events: impl IntoIterator<Item = Event>, pruned: &[u64], out: &mut Vec<Event>) {
    for mut e in events {
        e.ids.retain(|id| pruned.binary_search(id).is_err());
        if event_stands(&e) {
            out.push(e);
        }
    }
}

/// Whether an event still says something: a merge or split joins two objects, any other
/// event names one.
pub(super) fn event_stands(e: &Event) -> bool {
    match e.kind {
        EventKind::Merge | EventKind::Split => e.ids.len() > 1,
        _ => !e.ids.is_empty(),
    }
}
