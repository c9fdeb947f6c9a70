//! The tracker on scripted label sequences, and the pipeline's stream contract.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::track::{EventKind, ObjectTracker, TrackConfig, TrackingSummary};
use fluxcore::{ColorView, EdgeConfig, EdgeIndicators, Error, FrameView, Pipeline, PipelineConfig};
use ndarray::{Array2, Array3};

mod common;
use common::{labels, random_script, track, Rng, H, W};

/// A rectangle of label `l` with top-left (x, y) and size (w, h).
fn paint(labels: &mut Array2<u32>, l: u32, x: i64, y: i64, w: i64, h: i64) {
    for yy in y.max(0)..(y + h).min(H as i64) {
        for xx in x.max(0)..(x + w).min(W as i64) {
            labels[(yy as usize, xx as usize)] = l;
        }
    }
}

/// Runs the tracker over scripted frames: `script(t)` lists (x, y, w, h) rectangles; touching
/// or overlapping rectangles become one region (one label).
fn run(
    n: usize,
    cfg: TrackConfig,
    script: impl Fn(usize) -> Vec<(i64, i64, i64, i64)>,
) -> (Vec<Vec<(u64, f64)>>, TrackingSummary) {
    let mut tracker = ObjectTracker::new(cfg).unwrap();
    let edges = EdgeIndicators::new(EdgeConfig::default()).unwrap();
    let ir = Array2::<u8>::from_elem((H, W), 100);
    let mut per_frame = Vec::new();
    for t in 0..n {
        let objects = track(&mut tracker, t, &labels(&script(t)), &ir, &edges);
        let mut row: Vec<(u64, f64)> = objects.iter().map(|o| (o.id, o.centroid.0)).collect();
        row.sort_by(|a, b| a.1.total_cmp(&b.1));
        per_frame.push(row);
    }
    (per_frame, tracker.finish())
}

fn crossing(t: usize) -> Vec<(i64, i64, i64, i64)> {
    // Two 8x20 blocks walking towards each other at 1 px/frame on one row; they overlap
    // (one region) from about frame 26 to 44.
    let t = t as i64;
    vec![(10 + t, 20, 8, 20), (100 - t, 20, 8, 20)]
}

#[test]
fn a_crossing_keeps_both_ids_and_reports_merge_then_split() {
    let (frames, summary) = run(70, TrackConfig::default(), crossing);
    let (left, right) = (frames[0][0].0, frames[0][1].0);
    assert_ne!(left, right);
    // After the crossing the one that came from the left is on the right.
    let last = &frames[69];
    assert_eq!(last.len(), 2);
    assert_eq!(last[1].0, left, "{last:?}");
    assert_eq!(last[0].0, right, "{last:?}");
    let kinds: Vec<EventKind> = summary.events.iter().map(|e| e.kind).collect();
    assert_eq!(
        kinds,
        vec![
            EventKind::Appearance,
            EventKind::Appearance,
            EventKind::Merge,
            EventKind::Split
        ]
    );
    let merge = &summary.events[2];
    let split = &summary.events[3];
    // The blocks first touch when their gap closes: 10 + t + 8 >= 100 - t  <=>  t >= 41
    assert_eq!(merge.frame, 41);
    assert!(
        split.frame > merge.frame + 8 && split.frame < 60,
        "{split:?}"
    );
    let mut ids = vec![left, right];
    ids.sort_unstable();
    assert_eq!(merge.ids, ids);
    assert_eq!(split.ids, ids);
    assert_eq!(summary.trajectories.len(), 2);
}

#[test]
fn without_cluster_analysis_the_ids_still_survive_but_share_the_group() {
    let cfg = TrackConfig {
        cluster_analysis: false,
        ..TrackConfig::default()
    };
    let (frames, _) = run(70, cfg, crossing);
    // During the merge (frames 41..=49) both members report the group's pixels.
    let mid = &frames[45];
    assert_eq!(mid.len(), 2);
    assert!((mid[0].1 - mid[1].1).abs() < 1e-9);
}

#[test]
fn a_lost_object_coasts_and_is_found_again_then_disappears() {
    // One block moving right, invisible in frames 20..24, gone for good from 40.
    let script = |t: usize| {
        if (20..24).contains(&t) || t >= 40 {
            vec![]
        } else {
            vec![(5 + 2 * t as i64, 20, 8, 20)]
        }
    };
    let cfg = TrackConfig::default();
    let (frames, summary) = run(40 + cfg.max_coast + 5, cfg, script);
    let id = frames[0][0].0;
    assert_eq!(frames[30][0].0, id, "re-found under the same id");
    assert_eq!(summary.trajectories.len(), 1);
    let events: Vec<(u64, EventKind)> = summary.events.iter().map(|e| (e.frame, e.kind)).collect();
    assert_eq!(
        events,
        vec![(0, EventKind::Appearance), (39, EventKind::Disappearance)]
    );
}

#[test]
fn the_segment_filter_drops_blips_and_static_clutter() {
    // A mover, a 3-frame blip, and a block that flickers in place for the whole sequence.
    let script = |t: usize| {
        let mut v = vec![(5 + t as i64, 5, 8, 20)];
        if (10..13).contains(&t) {
            v.push((60, 40, 6, 6));
        }
        v.push((100, 35, 8, 8));
        v
    };
    let (_, summary) = run(40, TrackConfig::default(), script);
    assert_eq!(summary.trajectories.len(), 1);
    assert_eq!(summary.pruned.len(), 2);
    assert!(summary
        .events
        .iter()
        .all(|e| e.ids == vec![summary.trajectories[0].id]));
}

#[test]
fn objects_entering_as_one_region_are_separated_back_to_their_first_frame() {
    // Two blocks side by side, touching (one region) for 30 frames, then one turns away.
    let script = |t: usize| {
        let t = t as i64;
        let dy = if t < 30 { 0 } else { t - 30 };
        vec![(10 + t, 10, 8, 20), (18 + t, 10 + dy, 8, 20)]
    };
    let (frames, summary) = run(60, TrackConfig::default(), script);
    assert_eq!(
        frames[10].len(),
        1,
        "online, the pair is one object at first"
    );
    assert_eq!(summary.trajectories.len(), 2);
    for t in &summary.trajectories {
        assert_eq!(t.observations[0].frame, 0, "id {} starts at frame 0", t.id);
        assert_eq!(t.observations.len(), 60);
        // Each is a block 8 wide: the backward cut keeps them apart.
        let o = t.observations[5].object;
        assert!((7..=10).contains(&o.bbox.width()), "{o:?}");
    }
    let left = &summary
        .trajectories
        .iter()
        .find(|t| t.observations[59].object.centroid.1 < 25.0)
        .unwrap();
    // The one that kept to the row is the left block in frame 5 (columns 15..=22).
    let cx = left.observations[5].object.centroid.0;
    assert!((17.0..=20.0).contains(&cx), "{cx}");
    assert!(summary.events.iter().any(|e| e.kind == EventKind::Split));
    let revise_off = TrackConfig {
        revise_window: 0,
        ..TrackConfig::default()
    };
    let (_, summary) = run(60, revise_off, script);
    let starts: Vec<u64> = summary
        .trajectories
        .iter()
        .map(|t| t.observations[0].frame)
        .collect();
    assert!(starts.iter().any(|&s| s > 25), "{starts:?}");
}

#[test]
fn tracker_inputs_are_checked() {
    let mut tracker = ObjectTracker::new(TrackConfig::default()).unwrap();
    let edges = EdgeIndicators::new(EdgeConfig::default()).unwrap();
    let ir = Array2::<u8>::zeros((H, W));
    let small = Array2::<u32>::zeros((H, W - 1));
    let err = tracker
        .update(0, small.view(), FrameView::U8(ir.view()), None, &edges)
        .unwrap_err();
    assert!(matches!(err, Error::SizeMismatch { .. }), "{err}");
    let labels = Array2::<u32>::zeros((H, W));
    tracker
        .update(0, labels.view(), FrameView::U8(ir.view()), None, &edges)
        .unwrap();
    let err = tracker
        .update(2, labels.view(), FrameView::U8(ir.view()), None, &edges)
        .unwrap_err();
    assert!(err.to_string().contains("without gaps"), "{err}");
    let bad = TrackConfig {
        min_member_fraction: 2.0,
        ..TrackConfig::default()
    };
    let err = ObjectTracker::new(bad).unwrap_err();
    assert!(err.to_string().contains("min_member_fraction"), "{err}");
}

fn moving_square(t: usize) -> (Array2<u8>, Array3<u8>) {
    let mut ir = Array2::<u8>::from_elem((H, W), 40);
    let mut rgb = Array3::<u8>::from_elem((H, W, 3), 90);
    let x0 = 5 + 2 * t;
    for y in 20..36 {
        for x in x0..(x0 + 10).min(W) {
            ir[(y, x)] = 200;
            rgb[(y, x, 0)] = 220;
        }
    }
    (ir, rgb)
}

#[test]
fn pipeline_gives_one_result_per_frame_in_order() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    assert_eq!(p.latency(), 5);
    let mut indices = Vec::new();
    let mut ids = Vec::new();
    for t in 0..30 {
        let (ir, rgb) = moving_square(t);
        if let Some(f) = p
            .update(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))
            .unwrap()
        {
            assert_eq!(f.index as usize + 5, t);
            indices.push(f.index);
            ids.extend(f.objects.iter().map(|o| o.id));
            // The object is where the square was in the frame the result describes.
            if let Some(o) = f.objects.first() {
                let want = 5.0 + 2.0 * f.index as f64 + 4.5;
                assert!(
                    (o.centroid.0 - want).abs() < 3.0,
                    "{} vs {want}",
                    o.centroid.0
                );
            }
        }
    }
    let (tail, summary) = p.finish().unwrap();
    indices.extend(tail.iter().map(|f| f.index));
    assert_eq!(indices, (0..30).collect::<Vec<u64>>());
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids, vec![1], "one square, one id");
    assert_eq!(summary.trajectories.len(), 1);
    assert_eq!(p.frames_in(), 0, "finish resets the stream");
}

#[test]
fn pipeline_rejects_mixed_modalities_and_sizes_and_stays_usable() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let (ir, rgb) = moving_square(0);
    p.update(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))
        .unwrap();
    let err = p.update(FrameView::U8(ir.view()), None).unwrap_err();
    assert!(
        matches!(
            err,
            Error::Modality {
                frame: 1,
                with_rgb: true
            }
        ),
        "{err}"
    );
    let small = Array3::<u8>::zeros((H, W - 2, 3));
    let err = p
        .update(FrameView::U8(ir.view()), Some(ColorView::U8(small.view())))
        .unwrap_err();
    assert!(matches!(err, Error::SizeMismatch { .. }), "{err}");
    let other = Array2::<u8>::zeros((H + 1, W));
    let big = Array3::<u8>::zeros((H + 1, W, 3));
    let err = p
        .update(FrameView::U8(other.view()), Some(ColorView::U8(big.view())))
        .unwrap_err();
    assert!(matches!(err, Error::ShapeMismatch { .. }), "{err}");
    assert_eq!(p.frames_in(), 1);
    for t in 1..12 {
        let (ir, rgb) = moving_square(t);
        p.update(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))
            .unwrap();
    }
    let (tail, _) = p.finish().unwrap();
    assert_eq!(tail.len(), 5);
}

#[test]
fn pipeline_config_reads_toml_and_names_unknown_keys() {
    let cfg = PipelineConfig::from_toml_str(
        "[flux]\nthreshold = 6.0\n[segment.contour]\nc = 2.0\n[track]\nmax_coast = 3\n",
    )
    .unwrap();
    assert_eq!(cfg.flux.threshold, fluxcore::Threshold::Fixed(6.0));
    assert_eq!(cfg.segment.contour.c, 2.0);
    assert_eq!(cfg.track.max_coast, 3);
    assert_eq!(cfg.track.gate, TrackConfig::default().gate);
    let back = PipelineConfig::from_toml_str(&cfg.to_toml_string()).unwrap();
    assert_eq!(back, cfg);
    let err = PipelineConfig::from_toml_str("[track]\nmax_coats = 3\n").unwrap_err();
    assert!(err.to_string().contains("max_coats"), "{err}");
    let err = PipelineConfig::from_toml_str("[track]\ngate = -1.0\n").unwrap_err();
    assert!(err.to_string().contains("gate"), "{err}");
}

#[test]
fn random_scripts_never_panic_and_keep_ids_consistent() {
    for seed in 1..=12u64 {
        let (frames, summary) = run(120, TrackConfig::default(), random_script(seed));
        for row in &frames {
            let mut ids: Vec<u64> = row.iter().map(|o| o.0).collect();
            ids.sort_unstable();
            let n = ids.len();
            ids.dedup();
            assert_eq!(ids.len(), n, "seed {seed}: an id twice in one frame");
        }
        for t in &summary.trajectories {
            assert!(
                t.observations.windows(2).all(|w| w[0].frame < w[1].frame),
                "seed {seed}"
            );
            assert!(t.observations.iter().all(|o| o.object.area > 0));
        }
        let mut ids: Vec<u64> = summary.trajectories.iter().map(|t| t.id).collect();
        ids.extend(&summary.pruned);
        let n = ids.len();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), n, "seed {seed}: kept and pruned ids overlap");
    }
}

#[test]
fn the_pipeline_survives_noise_and_blank_frames() {
    let mut rng = Rng(7);
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    for t in 0..40 {
        let blank = t % 10 < 3;
        let ir = Array2::from_shape_fn((H, W), |_| if blank { 0 } else { rng.below(256) as u8 });
        let rgb = Array3::from_shape_fn((H, W, 3), |_| rng.below(256) as u8);
        p.update(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))
            .unwrap();
    }
    let (tail, _) = p.finish().unwrap();
    assert_eq!(tail.len(), 5);
    // float and 16-bit IR streams, IR only.
    for kind in 0..2 {
        let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
        for t in 0..12 {
            let (ir, _) = moving_square(t);
            match kind {
                0 => p
                    .update(FrameView::F32(ir.mapv(f32::from).view()), None)
                    .unwrap(),
                _ => p
                    .update(FrameView::U16(ir.mapv(|v| u16::from(v) * 257).view()), None)
                    .unwrap(),
            };
        }
        assert_eq!(p.finish().unwrap().0.len(), 5);
    }
}

/// Labelled rectangles `(label, x, y, w, h)`.
type Pieces = Vec<(u32, i64, i64, i64, i64)>;
/// Per frame, the ids and column ranges `(id, x0, x1)` of the objects.
type Boxes = Vec<Vec<(u64, usize, usize)>>;

/// Runs the tracker on labelled rectangles `(label, x, y, w, h)` over an IR frame painted by
/// `ir(t)`; returns the ids and boxes `(id, x0, x1)` of every frame and the summary.
fn run_pieces(
    n: usize,
    cfg: TrackConfig,
    ir: impl Fn(usize) -> Array2<u8>,
    script: impl Fn(usize) -> Pieces,
) -> (Boxes, TrackingSummary) {
    let mut tracker = ObjectTracker::new(cfg).unwrap();
    let edges = EdgeIndicators::new(EdgeConfig::default()).unwrap();
    let mut per_frame = Vec::new();
    for t in 0..n {
        let mut labels = Array2::<u32>::zeros((H, W));
        for (l, x, y, w, h) in script(t) {
            paint(&mut labels, l, x, y, w, h);
        }
        let objects = track(&mut tracker, t, &labels, &ir(t), &edges);
        let mut row: Vec<(u64, usize, usize)> = objects
            .iter()
            .map(|o| (o.id, o.bbox.x0, o.bbox.x1))
            .collect();
        row.sort_unstable();
        per_frame.push(row);
    }
    (per_frame, tracker.finish())
}

/// IR 100 with warm rectangles `(x, y, w, h)` of 150.
fn warm(rects: &[(i64, i64, i64, i64)]) -> Array2<u8> {
    let mut f = Array2::<u8>::from_elem((H, W), 100);
    let mut l = Array2::<u32>::zeros((H, W));
    for &(x, y, w, h) in rects {
        paint(&mut l, 1, x, y, w, h);
    }
    f.zip_mut_with(&l, |v, &m| {
        if m != 0 {
            *v = 150;
        }
    });
    f
}

/// A warm 44 x 16 vehicle moving right by one pixel a frame whose motion shows only at its
/// front and rear (8 pixels each: the uniform middle has no temporal change).
fn van(t: usize) -> (i64, Pieces) {
    let x = 5 + t as i64;
    (x, vec![(1, x, 20, 8, 16), (2, x + 36, 20, 8, 16)])
}

#[test]
fn the_front_and_rear_of_one_warm_vehicle_are_one_object() {
    let (per_frame, summary) = run_pieces(
        30,
        TrackConfig::default(),
        |t| warm(&[(van(t).0, 20, 44, 16)]),
        |t| van(t).1,
    );
    for (t, row) in per_frame.iter().enumerate() {
        let x = van(t).0 as usize;
        assert_eq!(row, &vec![(1, x, x + 44)], "frame {t}");
    }
    assert_eq!(summary.trajectories.len(), 1);
    // The paper's tracker sees two objects.
    let (per_frame, _) = run_pieces(
        30,
        TrackConfig::paper(),
        |t| warm(&[(van(t).0, 20, 44, 16)]),
        |t| van(t).1,
    );
    assert!(per_frame.iter().all(|row| row.len() == 2));
}

/// A warm 30 x 22 vehicle moving right by one pixel a frame, seen whole for 10 frames;
/// then its motion falls into two touching pieces, the cab (a third of it) and the body.
fn van_in_pieces(t: usize) -> (i64, Pieces) {
    let x = 5 + t as i64;
    if t < 10 {
        (x, vec![(1, x, 18, 30, 22)])
    } else {
        (x, vec![(1, x, 18, 14, 10), (2, x + 10, 28, 20, 12)])
    }
}

#[test]
fn touching_pieces_of_one_track_stay_one_object() {
    let (per_frame, summary) = run_pieces(
        30,
        TrackConfig::default(),
        |t| warm(&[(van_in_pieces(t).0, 18, 30, 22)]),
        |t| van_in_pieces(t).1,
    );
    for (t, row) in per_frame.iter().enumerate() {
        let x = van_in_pieces(t).0 as usize;
        assert_eq!(row, &vec![(1, x, x + 30)], "frame {t}");
    }
    assert_eq!(summary.trajectories.len(), 1);
}

#[test]
fn two_objects_with_background_between_stay_two() {
    // The same two pieces, but only they are warm: the road shows between them.
    let (per_frame, summary) = run_pieces(
        30,
        TrackConfig::default(),
        |t| {
            let x = van(t).0;
            warm(&[(x, 20, 8, 16), (x + 36, 20, 8, 16)])
        },
        |t| van(t).1,
    );
    assert!(per_frame.iter().all(|row| row.len() == 2));
    assert_eq!(summary.trajectories.len(), 2);
}

#[test]
fn a_walker_above_a_vehicle_at_the_frames_edge_stays_apart_from_it() {
    // Pavement (80) above row 25, road (120) below; a warm walker on the pavement and a warm
    // van on the road, both at the right edge, where the band right of the pair is cut
    // off. The road between them differs from the pavement above and the band left of the
    // pair (mostly pavement), not from the road below: not a bridge of the objects.
    let script = |_t: usize| vec![(1, 112, 4, 6, 18), (2, 100, 36, 20, 8)];
    let ir = |_t: usize| {
        let mut f = Array2::<u8>::from_shape_fn((H, W), |(y, _)| if y < 25 { 80 } else { 120 });
        for (_, x, y, w, h) in script(0) {
            f.slice_mut(ndarray::s![
                y as usize..(y + h) as usize,
                x as usize..(x + w) as usize
            ])
            .fill(150);
        }
        f
    };
    let (per_frame, _) = run_pieces(20, TrackConfig::default(), ir, script);
    for (t, row) in per_frame.iter().enumerate() {
        assert_eq!(row.len(), 2, "frame {t}: {row:?}");
    }
}

#[test]
fn two_tracks_that_separate_across_a_warm_band_still_split() {
    // Two objects seen apart walk away from each other; from frame 10 the ground between
    // them is warm (a bridge that is not background): moving apart, they stay two.
    let script = |t: usize| {
        let d = t as i64 / 2;
        vec![(1, 50 - d, 20, 10, 16), (2, 66 + d, 20, 10, 16)]
    };
    let ir = |t: usize| {
        let d = t as i64 / 2;
        if t < 10 {
            warm(&[])
        } else {
            warm(&[(60 - d, 20, 6 + 2 * d, 16)])
        }
    };
    // Without the velocity test the warm bridge would join them.
    let any_speed = TrackConfig {
        join_velocity_tolerance: 100.0,
        ..TrackConfig::default()
    };
    let (joined, _) = run_pieces(25, any_speed, ir, script);
    assert!(joined[10..].iter().all(|row| row.len() == 1), "{joined:?}");
    let (per_frame, summary) = run_pieces(25, TrackConfig::default(), ir, script);
    for (t, row) in per_frame.iter().enumerate() {
        let ids: Vec<u64> = row.iter().map(|r| r.0).collect();
        assert_eq!(ids, vec![1, 2], "frame {t}");
    }
    assert_eq!(summary.trajectories.len(), 2);
}

#[test]
fn the_paper_preset_turns_the_additions_off() {
    let p = TrackConfig::paper();
    assert!(!p.join_fragments && !p.absorb_any_size && !p.stationary);
    assert_eq!(p.hidden_box_fraction, 0.0);
    assert_eq!(
        TrackConfig {
            join_fragments: true,
            absorb_any_size: true,
            stationary: true,
            hidden_box_fraction: 0.5,
            ..p
        },
        TrackConfig::default()
    );
    for bad in [
        TrackConfig {
            hidden_box_fraction: 1.5,
            ..TrackConfig::default()
        },
        TrackConfig {
            join_bridge_fraction: 1.5,
            ..TrackConfig::default()
        },
        TrackConfig {
            join_max_gap: -1.0,
            ..TrackConfig::default()
        },
        TrackConfig {
            join_velocity_tolerance: f32::NAN,
            ..TrackConfig::default()
        },
    ] {
        assert!(matches!(ObjectTracker::new(bad), Err(Error::Config(_))));
    }
}
