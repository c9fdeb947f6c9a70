//! Bounded history (`ObjectTracker::with_keep_history(false)`): the same result as the
//! default mode where nothing has to be decided early, and bounded memory on long streams.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

use fluxcore::track::{
    Event, EventKind, ObjectTracker, Retained, TrackConfig, TrackedObject, TrackingSummary,
};
use fluxcore::{EdgeConfig, EdgeIndicators};
use ndarray::Array2;

mod common;
use common::{labels, random_script, track, Rects, H, W};

/// A scripted scene: the rectangles of each frame.
type Script<'a> = &'a dyn Fn(usize) -> Rects;

/// What one run gave: the objects of every frame, what each frame handed out, and `finish`.
struct Run {
    objects: Vec<Vec<TrackedObject>>,
    ended: Vec<(u64, TrackingSummary)>,
    finish: TrackingSummary,
    /// `retained()` after every frame.
    retained: Vec<Retained>,
}

fn run(n: usize, cfg: TrackConfig, keep: bool, script: impl Fn(usize) -> Rects) -> Run {
    let mut tracker = ObjectTracker::new(cfg).unwrap().with_keep_history(keep);
    let edges = EdgeIndicators::new(EdgeConfig::default()).unwrap();
    let ir = Array2::<u8>::from_elem((H, W), 100);
    let mut out = Run {
        objects: Vec::new(),
        ended: Vec::new(),
        finish: TrackingSummary::default(),
        retained: Vec::new(),
    };
    for t in 0..n {
        let objects = track(&mut tracker, t, &labels(&script(t)), &ir, &edges);
        out.objects.push(objects.to_vec());
        let e = tracker.ended();
        if !keep {
            assert!(
                e.trajectories.windows(2).all(|w| w[0].id < w[1].id),
                "by id"
            );
        } else {
            assert_eq!(
                e,
                &TrackingSummary::default(),
                "nothing ends early by default"
            );
        }
        if *e != TrackingSummary::default() {
            out.ended.push((t as u64, e.clone()));
        }
        out.retained.push(tracker.retained());
    }
    out.finish = tracker.finish();
    out
}

/// Everything a bounded run handed out, merged: pieces of one id joined in frame order,
/// events and pruned ids sorted.
fn union(r: &Run) -> TrackingSummary {
    let mut by_id: BTreeMap<u64, Vec<fluxcore::track::Observation>> = BTreeMap::new();
    let mut events: Vec<Event> = Vec::new();
    let mut pruned = Vec::new();
    for s in r.ended.iter().map(|e| &e.1).chain([&r.finish]) {
        for t in &s.trajectories {
            by_id.entry(t.id).or_default().extend(&t.observations);
        }
        events.extend(s.events.iter().cloned());
        pruned.extend(&s.pruned);
    }
    for obs in by_id.values() {
        assert!(
            obs.windows(2).all(|w| w[0].frame < w[1].frame),
            "pieces in order"
        );
    }
    sorted(TrackingSummary {
        trajectories: by_id
            .into_iter()
            .map(|(id, observations)| fluxcore::Trajectory { id, observations })
            .collect(),
        events,
        pruned,
    })
}

fn sorted(mut s: TrackingSummary) -> TrackingSummary {
    s.events.sort_by(|a, b| {
        (a.frame, a.kind.as_str(), &a.ids).cmp(&(b.frame, b.kind.as_str(), &b.ids))
    });
    s.pruned.sort_unstable();
    s
}

/// Runs both modes and checks that they agree: the same objects online, and what the bounded
/// run handed out is what the default run's `finish` returned.
fn both(n: usize, cfg: TrackConfig, script: impl Fn(usize) -> Rects) -> (Run, Run) {
    let kept = run(n, cfg, true, &script);
    let bounded = run(n, cfg, false, &script);
    assert_eq!(kept.objects, bounded.objects, "the online results differ");
    assert_eq!(union(&bounded), sorted(kept.finish.clone()));
    (kept, bounded)
}

fn crossing(t: usize) -> Rects {
    let t = t as i64;
    vec![(10 + t, 20, 8, 20), (100 - t, 20, 8, 20)]
}

/// Two blocks side by side, one region for 30 frames, then one turns away (a group birth
/// that `finish` revises back to frame 0).
fn side_by_side(t: usize) -> Rects {
    let t = t as i64;
    let dy = if t < 30 { 0 } else { (t - 30).min(25) };
    vec![(10 + t, 10, 8, 20), (18 + t, 10 + dy, 8, 20)]
}

#[test]
fn bounded_history_hands_out_the_default_result_over_the_frames() {
    let cfg = TrackConfig::default();
    let horizon = ObjectTracker::new(cfg).unwrap().history_horizon() as usize;
    // Each script, then empty frames past the horizon, so that everything is handed out
    // while streaming and `finish` has nothing left.
    let blips = |t: usize| {
        let mut v = vec![(5 + t as i64, 5, 8, 20)];
        if (10..13).contains(&t) {
            v.push((60, 40, 6, 6));
        }
        if t < 40 {
            v.push((100, 35, 8, 8));
        }
        v
    };
    let scripts: [(&str, Script<'_>, usize); 3] = [
        ("crossing", &crossing, 70),
        ("side_by_side", &side_by_side, 60),
        ("blips", &blips, 40),
    ];
    for (name, script, n) in scripts {
        let gap = |t: usize| if t < n { script(t) } else { vec![] };
        let (kept, bounded) = both(n + horizon + 20, cfg, gap);
        assert!(!kept.finish.trajectories.is_empty(), "{name}");
        assert_eq!(
            bounded.finish,
            TrackingSummary::default(),
            "{name}: all handed out"
        );
        let last = bounded.retained.last().unwrap();
        assert_eq!(
            (
                last.open_tracks,
                last.ended_tracks,
                last.observations,
                last.events
            ),
            (0, 0, 0, 0),
            "{name}: nothing held"
        );
        // Cut short (objects still in view), `finish` has the rest.
        let (_, bounded) = both(n, cfg, script);
        assert!(!bounded.finish.trajectories.is_empty(), "{name}");
    }
    // The revision happened in bounded mode too: both start at frame 0.
    let (_, bounded) = both(60 + horizon + 20, cfg, |t| {
        if t < 60 {
            side_by_side(t)
        } else {
            vec![]
        }
    });
    let u = union(&bounded);
    assert_eq!(u.trajectories.len(), 2);
    assert!(u.trajectories.iter().all(|t| t.observations[0].frame == 0));
    assert!(u.events.iter().any(|e| e.kind == EventKind::Split));
}

#[test]
fn random_scripts_give_the_same_result_in_both_modes() {
    for seed in 1..=16u64 {
        both(200, TrackConfig::default(), random_script(seed));
    }
}

#[test]
fn a_split_decided_at_the_horizon_agrees_when_both_live_on() {
    // After the split both keep moving (up and down in place) for much longer than the
    // horizon: the pair is decided while both are open. The parent's masks from before the
    // split have left its window by then, as at `finish`, so nothing is revised in either
    // mode and the results still agree.
    let script = |t: usize| {
        let t = t as i64;
        let x = 10 + t.min(40);
        let dy = if t < 30 { 0 } else { (t - 30).min(25) };
        let wobble = (t / 10) % 2;
        vec![(x, 10 + wobble, 8, 20), (x + 8, 10 + dy + wobble, 8, 20)]
    };
    let cfg = TrackConfig {
        revise_window: 40,
        ..TrackConfig::default()
    };
    // Short of the pieces (2 * (horizon + revise_window + 1) = 214 observations).
    let (kept, bounded) = both(210, cfg, script);
    assert_eq!(kept.finish.trajectories.len(), 2);
    assert_eq!(bounded.finish.trajectories.len(), 2);
    // No revision in either mode: the child starts at the split.
    assert!(kept.finish.trajectories[1].observations[0].frame >= 30);
}

#[test]
fn memory_is_bounded_with_objects_coming_stopping_and_one_standing_forever() {
    // A walker enters every 90 frames and crosses at 1 px/frame, but every third one stops
    // half way (and so vanishes from the motion regions) for good; and a block enters at
    // the start, moves for 20 frames and then stands for the whole stream.
    let cfg = TrackConfig::default();
    let tracker = ObjectTracker::new(cfg).unwrap();
    let horizon = tracker.history_horizon() as usize;
    let n = 12_000;
    let script = |t: usize| {
        let t = t as i64;
        let mut v = vec![(100 - t.min(20), 40, 10, 12)];
        let k = t / 90;
        let age = t % 90;
        let stop = if k % 3 == 2 { 45 } else { 90 };
        if age < stop {
            v.push((age, 5, 8, 20));
        }
        v
    };
    let r = run(n, cfg, false, script);
    let walkers = n / 90;
    // Every walker but the last one or two handed out while streaming, with its whole walk.
    let handed: Vec<_> = r
        .ended
        .iter()
        .flat_map(|e| e.1.trajectories.iter())
        .collect();
    let standing = r.objects[0]
        .iter()
        .find(|o| o.centroid.0 > 50.0)
        .unwrap()
        .id;
    let walks = handed.iter().filter(|t| t.id != standing).count();
    assert!(walks + 3 >= walkers, "{walks} of {walkers}");
    // The standing block came out in pieces that join up with `finish`'s rest.
    let mut frames: Vec<u64> = handed
        .iter()
        .filter(|t| t.id == standing)
        .flat_map(|t| t.observations.iter().map(|o| o.frame))
        .collect();
    assert!(frames.len() > n / 2, "{}", frames.len());
    let rest = r
        .finish
        .trajectories
        .iter()
        .find(|t| t.id == standing)
        .unwrap();
    frames.extend(rest.observations.iter().map(|o| o.frame));
    assert_eq!(frames, (0..n as u64).collect::<Vec<_>>());
    // What it holds stops growing: the same bounds in the last quarter as in the second.
    let max = |rs: &[Retained]| {
        rs.iter().fold(Retained::default(), |m, r| Retained {
            open_tracks: m.open_tracks.max(r.open_tracks),
            ended_tracks: m.ended_tracks.max(r.ended_tracks),
            observations: m.observations.max(r.observations),
            masks: m.masks.max(r.masks),
            events: m.events.max(r.events),
            graph_nodes: m.graph_nodes.max(r.graph_nodes),
        })
    };
    let q = n / 4;
    let (second, last) = (max(&r.retained[q..2 * q]), max(&r.retained[3 * q..]));
    assert_eq!(last.graph_nodes, second.graph_nodes, "{second:?} {last:?}");
    assert_eq!(last.masks, second.masks, "{second:?} {last:?}");
    // Absolute bounds: at most 2 regions a frame over 2 horizons of graph; a few tracks;
    // the standing block's two pieces of observations and two walkers'.
    assert!(last.graph_nodes <= 2 * 2 * horizon, "{last:?}");
    assert!(last.open_tracks + last.ended_tracks <= 4, "{last:?}");
    assert!(last.events <= 8, "{last:?}");
    let piece = horizon + cfg.revise_window + 1;
    assert!(last.observations <= 2 * piece + 2 * 90, "{last:?}");
}

#[test]
fn everything_stopping_at_once_is_handed_out_in_one_frame() {
    let cfg = TrackConfig::default();
    let stop = 50;
    let script = |t: usize| {
        if t >= stop {
            return vec![];
        }
        let t = t as i64;
        (0..4)
            .flat_map(|row| (0..2).map(move |col| (5 + 50 * col + t, 2 + 15 * row, 8, 10)))
            .collect()
    };
    let n = stop + cfg.max_coast + 10;
    let (_, bounded) = both(n, cfg, script);
    assert_eq!(bounded.ended.len(), 1, "{:?}", bounded.ended);
    let (frame, ended) = &bounded.ended[0];
    assert_eq!(ended.trajectories.len(), 8);
    // The frame in which they ended: lost for longer than max_coast.
    assert_eq!(*frame as usize, stop + cfg.max_coast);
    assert_eq!(
        ended.events.len(),
        16,
        "appearance and disappearance of each"
    );
    assert_eq!(bounded.finish, TrackingSummary::default());
}
