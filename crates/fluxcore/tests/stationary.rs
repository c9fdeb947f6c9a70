//! Objects that stop: the tracker's stationary stage on scripted IR frames and regions.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::track::{EventKind, ObjectTracker, TrackConfig, TrackState, TrackingSummary};
use fluxcore::{EdgeConfig, EdgeIndicators};
use ndarray::Array2;

mod common;
use common::{track, H, W};

/// Width and height of the warm object.
const OW: usize = 8;
const OH: usize = 20;

/// Deterministic noise in [-4, 4).
fn noise(t: usize, i: usize) -> f32 {
    let mut z = (t as u64) << 32 ^ i as u64 ^ 0x9e37_79b9_7f4a_7c15;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32 * 8.0 - 4.0
}

/// One frame of the script: warm objects in IR (top-left corners) and motion regions.
struct Frame {
    objects: Vec<(usize, usize)>,
    regions: Vec<(usize, usize)>,
    /// Rows of each region, from its top.
    region_rows: usize,
    /// Camera gain and offset of the frame.
    gain: f32,
    offset: f32,
}

impl Frame {
    /// Regions of `rows` rows from their tops (a part of the object seen moving).
    fn with_region_rows(self, rows: usize) -> Frame {
        Frame {
            region_rows: rows,
            ..self
        }
    }

    fn plain(objects: Vec<(usize, usize)>, regions: Vec<(usize, usize)>) -> Frame {
        Frame {
            objects,
            regions,
            region_rows: OH,
            gain: 1.0,
            offset: 0.0,
        }
    }
}

/// Per frame, the objects the tracker reports: (id, state, left column).
type Reported = Vec<Vec<(u64, TrackState, usize)>>;

fn run(n: usize, cfg: TrackConfig, script: impl Fn(usize) -> Frame) -> (Reported, TrackingSummary) {
    let mut tracker = ObjectTracker::new(cfg).unwrap();
    let edges = EdgeIndicators::new(EdgeConfig::default()).unwrap();
    let mut out = Vec::new();
    for t in 0..n {
        let f = script(t);
        let mut ir = Array2::<f32>::zeros((H, W));
        for ((y, x), v) in ir.indexed_iter_mut() {
            // A textured background: a gradient and a stripe pattern.
            let bg = 80.0 + 0.3 * x as f32 + 6.0 * ((y / 6) % 2) as f32;
            let warm = f
                .objects
                .iter()
                .any(|&(ox, oy)| (ox..ox + OW).contains(&x) && (oy..oy + OH).contains(&y));
            let v0 = bg + if warm { 40.0 } else { 0.0 } + noise(t, y * W + x);
            *v = (f.gain * v0 + f.offset).clamp(0.0, 255.0);
        }
        let ir = ir.mapv(|v| v.round() as u8);
        let mut labels = Array2::<u32>::zeros((H, W));
        for (k, &(ox, oy)) in f.regions.iter().enumerate() {
            for y in oy..(oy + f.region_rows).min(H) {
                for x in ox..(ox + OW).min(W) {
                    labels[(y, x)] = k as u32 + 1;
                }
            }
        }
        let objects = track(&mut tracker, t, &labels, &ir, &edges);
        out.push(objects.iter().map(|o| (o.id, o.state, o.bbox.x0)).collect());
    }
    (out, tracker.finish())
}

fn kinds(s: &TrackingSummary) -> Vec<(u64, EventKind)> {
    s.events.iter().map(|e| (e.frame, e.kind)).collect()
}

/// Moves right by one pixel per frame in frames 0..30, stands in 30..110, moves on from
/// 110; the motion region is seen while it moves only.
fn stop_and_go(t: usize) -> Frame {
    let x = 10 + t.min(30) + t.saturating_sub(110);
    let moving = !(30..110).contains(&t);
    Frame::plain(vec![(x, 20)], if moving { vec![(x, 20)] } else { vec![] })
}

#[test]
fn a_stopped_object_keeps_its_id_box_and_state_then_moves_on() {
    let (frames, summary) = run(140, TrackConfig::default(), stop_and_go);
    assert_eq!(summary.trajectories.len(), 1, "{:?}", kinds(&summary));
    let traj = &summary.trajectories[0];
    // Reported in every frame but the one that tells it stands (the first try).
    assert!(
        traj.observations.len() >= 139,
        "{}",
        traj.observations.len()
    );
    for (t, row) in frames.iter().enumerate() {
        if t == 30 {
            continue;
        }
        assert_eq!(row.len(), 1, "frame {t}: {row:?}");
        let (id, state, x0) = row[0];
        assert_eq!(id, traj.id);
        let standing = (31..110).contains(&t);
        let want = if standing {
            TrackState::Stationary
        } else {
            TrackState::Moving
        };
        assert_eq!(state, want, "frame {t}");
        if standing {
            assert_eq!(x0, 40, "frame {t}: the held box");
        }
    }
    let k = kinds(&summary);
    assert_eq!(
        k,
        vec![
            (0, EventKind::Appearance),
            (30, EventKind::Stop),
            (110, EventKind::Start)
        ]
    );
    // Online, the first try is not reported, but the trajectory has it.
    assert!(traj.observations.iter().any(|o| o.frame == 30));
}

/// As [`stop_and_go`], but while it stands its legs (the bottom `OH / 4` rows) are still
/// seen moving.
fn stop_with_moving_legs(t: usize) -> Frame {
    let x = 10 + t.min(30) + t.saturating_sub(110);
    if (30..110).contains(&t) {
        let legs = 20 + OH - OH / 4;
        Frame::plain(vec![(x, 20)], vec![(x, legs)]).with_region_rows(OH / 4)
    } else {
        Frame::plain(vec![(x, 20)], vec![(x, 20)])
    }
}

#[test]
fn an_object_that_stops_while_its_legs_still_move_stands_whole() {
    let (frames, summary) = run(140, TrackConfig::default(), stop_with_moving_legs);
    assert_eq!(summary.trajectories.len(), 1, "{:?}", kinds(&summary));
    let traj = &summary.trajectories[0];
    let k = kinds(&summary);
    assert_eq!(k.len(), 3, "{k:?}");
    assert_eq!(k[1].1, EventKind::Stop, "{k:?}");
    assert_eq!(k[2], (110, EventKind::Start), "{k:?}");
    // The stop is told within a few frames of the legs' region replacing the whole.
    let stop = k[1].0 as usize;
    assert!((30..34).contains(&stop), "{k:?}");
    for (t, row) in frames
        .iter()
        .enumerate()
        .skip(stop + 2)
        .take(110 - stop - 2)
    {
        assert_eq!(row.len(), 1, "frame {t}: {row:?}");
        let (id, state, x0) = row[0];
        assert_eq!(
            (id, state, x0),
            (traj.id, TrackState::Stationary, 40),
            "frame {t}"
        );
    }
    // Reported with the whole object's box, not the legs'.
    for o in traj
        .observations
        .iter()
        .filter(|o| (36..110).contains(&o.frame))
    {
        let b = o.object.bbox;
        assert!(b.y1 - b.y0 >= OH - 2, "frame {}: {b:?}", o.frame);
    }
}

/// Moves right by one pixel per frame; from frame 30 only its bottom half is seen moving
/// (its top has lost its contrast to the motion detector, not to IR).
fn walks_seen_in_part(t: usize) -> Frame {
    let x = 10 + t;
    if t >= 30 {
        let lower = 20 + OH / 2;
        Frame::plain(vec![(x, 20)], vec![(x, lower)]).with_region_rows(OH / 2)
    } else {
        Frame::plain(vec![(x, 20)], vec![(x, 20)])
    }
}

#[test]
fn an_object_seen_in_part_while_it_walks_does_not_stop() {
    let (frames, summary) = run(80, TrackConfig::default(), walks_seen_in_part);
    assert_eq!(summary.trajectories.len(), 1, "{:?}", kinds(&summary));
    assert_eq!(kinds(&summary), vec![(0, EventKind::Appearance)]);
    for (t, row) in frames.iter().enumerate() {
        assert_eq!(row.len(), 1, "frame {t}: {row:?}");
        assert_eq!(row[0].1, TrackState::Moving, "frame {t}");
        assert_eq!(row[0].2, 10 + t, "frame {t}: it follows the region");
    }
}

/// Two objects walk towards each other and stop touching in frame 30 (columns 40..48 and
/// 48..56); their motion regions are seen while they move only.
fn meet_and_stand(t: usize) -> Frame {
    let (a, b) = (10 + t.min(30), 78 - t.min(30));
    let regions = if t < 30 {
        vec![(a, 20), (b, 20)]
    } else {
        vec![]
    };
    Frame::plain(vec![(a, 20), (b, 20)], regions)
}

/// Checks that two trajectories were kept and that every frame from `from` on reports two
/// objects with distinct ids of them; returns those frames' objects, left to right.
fn two_kept_apart(
    frames: &Reported,
    summary: &TrackingSummary,
    from: usize,
) -> Vec<Vec<(u64, TrackState, usize)>> {
    assert_eq!(summary.trajectories.len(), 2, "{:?}", kinds(summary));
    let ids: Vec<u64> = summary.trajectories.iter().map(|t| t.id).collect();
    let mut rows = Vec::new();
    for (t, row) in frames.iter().enumerate().skip(from) {
        let mut row = row.clone();
        row.sort_by_key(|o| o.2);
        assert_eq!(row.len(), 2, "frame {t}: {row:?}");
        assert!(row.iter().all(|o| ids.contains(&o.0)), "frame {t}: {row:?}");
        assert_ne!(row[0].0, row[1].0, "frame {t}");
        rows.push(row);
    }
    rows
}

#[test]
fn two_objects_that_stop_touching_stand_apart_with_their_ids() {
    let (frames, summary) = run(80, TrackConfig::default(), meet_and_stand);
    for (t, row) in (32..).zip(two_kept_apart(&frames, &summary, 32)) {
        for (o, x0) in row.iter().zip([40, 48]) {
            assert_eq!(o.1, TrackState::Stationary, "frame {t}: {row:?}");
            assert!(o.2.abs_diff(x0) <= 1, "frame {t}: the held boxes {row:?}");
        }
    }
}

/// [`meet_and_stand`] until frame 80, then both walk on to the right together, still
/// touching, their motion regions seen again.
fn meet_stand_and_walk_on(t: usize) -> Frame {
    if t < 80 {
        return meet_and_stand(t);
    }
    let (a, b) = (40 + (t - 80), 48 + (t - 80));
    Frame::plain(vec![(a, 20), (b, 20)], vec![(a, 20), (b, 20)])
}

#[test]
fn two_objects_that_stood_touching_walk_on_as_two() {
    let (frames, summary) = run(110, TrackConfig::default(), meet_stand_and_walk_on);
    two_kept_apart(&frames, &summary, 84);
}

#[test]
fn the_paper_setting_coasts_and_ends_as_before() {
    let cfg = TrackConfig {
        stationary: false,
        ..TrackConfig::default()
    };
    let (frames, summary) = run(140, cfg, stop_and_go);
    assert!(frames[60].is_empty());
    assert_eq!(summary.trajectories.len(), 2);
    assert!(!summary
        .events
        .iter()
        .any(|e| matches!(e.kind, EventKind::Stop | EventKind::Start)));
    assert!(frames.iter().flatten().all(|o| o.1 == TrackState::Moving));
}

#[test]
fn a_hot_thing_that_never_moved_is_no_object() {
    // A warm block standing from the start; its region flickers on in frames 10..20.
    let script = |t: usize| {
        Frame::plain(
            vec![(60, 20)],
            if (10..20).contains(&t) {
                vec![(60, 20)]
            } else {
                vec![]
            },
        )
    };
    let (frames, summary) = run(80, TrackConfig::default(), script);
    assert!(
        summary.trajectories.is_empty(),
        "{:?}",
        summary.trajectories
    );
    assert!(frames[40].is_empty() && frames[79].is_empty());
}

#[test]
fn an_object_that_leaves_unseen_leaves_no_ghost() {
    // Stops at x = 40 in frame 30 and vanishes in frame 70 without a motion region.
    let script = |t: usize| {
        let x = 10 + t.min(30);
        let objects = if t < 70 { vec![(x, 20)] } else { vec![] };
        Frame::plain(objects, if t < 30 { vec![(x, 20)] } else { vec![] })
    };
    let cfg = TrackConfig::default();
    let (frames, summary) = run(120, cfg, script);
    assert_eq!(frames[60].len(), 1);
    assert_eq!(frames[60][0].1, TrackState::Stationary);
    assert!(frames[71..].iter().all(|r| r.is_empty()), "a ghost");
    assert_eq!(summary.trajectories.len(), 1);
    let last = summary.trajectories[0].observations.last().unwrap().frame;
    assert_eq!(last, 69);
    assert!(kinds(&summary).contains(&(69, EventKind::Disappearance)));
}

#[test]
fn an_object_that_walks_away_takes_its_track_along() {
    // Stops in 30..90, then walks away seen; nothing stays at x = 40.
    let script = |t: usize| {
        let x = 10 + t.min(30) + 2 * t.saturating_sub(90);
        let moving = !(30..90).contains(&t);
        Frame::plain(vec![(x, 20)], if moving { vec![(x, 20)] } else { vec![] })
    };
    let (frames, summary) = run(120, TrackConfig::default(), script);
    assert_eq!(summary.trajectories.len(), 1);
    for row in &frames[95..] {
        assert_eq!(row.len(), 1, "{row:?}");
        assert_eq!(row[0].1, TrackState::Moving);
        assert!(row[0].2 > 45, "{row:?}");
    }
}

#[test]
fn a_gain_jump_and_a_passer_by_keep_the_standing_object_and_its_id() {
    // Stands in 30..; the camera's gain and offset jump in frame 60; another object walks
    // past just below it in frames 40..100 (its own region, two rows apart).
    let script = |t: usize| {
        let x = 10 + t.min(30);
        let mut f = Frame::plain(vec![(x, 20)], if t < 30 { vec![(x, 20)] } else { vec![] });
        if (40..100).contains(&t) {
            let px = W - 10 - 3 * (t - 40) / 2;
            f.objects.push((px, 42));
            f.regions.push((px, 42));
        }
        if t >= 60 {
            (f.gain, f.offset) = (1.25, 12.0);
        }
        f
    };
    let (frames, summary) = run(120, TrackConfig::default(), script);
    let first = frames[35][0].0;
    for (t, row) in frames.iter().enumerate().skip(31) {
        let standing: Vec<_> = row.iter().filter(|o| o.0 == first).collect();
        assert_eq!(standing.len(), 1, "frame {t}: {row:?}");
        assert_eq!(standing[0].2, 40, "frame {t}");
        assert_eq!(standing[0].1, TrackState::Stationary, "frame {t}");
    }
    assert_eq!(summary.trajectories.len(), 2, "{:?}", kinds(&summary));
}

#[test]
fn stationary_settings_are_checked() {
    for cfg in [
        TrackConfig {
            stationary_keep: 0.0,
            ..TrackConfig::default()
        },
        TrackConfig {
            background_rate: 1.5,
            ..TrackConfig::default()
        },
        TrackConfig {
            stationary_max_speed: f64::NAN,
            ..TrackConfig::default()
        },
    ] {
        assert!(ObjectTracker::new(cfg).is_err());
    }
}
