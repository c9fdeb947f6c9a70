//! Tests of the `stop_and_go` scene: walkers who stand still (limbs too), one who turns
//! back, one who stands next to another.

use std::collections::BTreeMap;

use crate::scenes::spec;
use crate::{scene, GtBox, Scene, SceneName};

/// The boxes of one id, by frame.
fn track(s: &Scene, id: u32) -> BTreeMap<usize, GtBox> {
    s.boxes
        .iter()
        .filter(|b| b.id == id)
        .map(|b| (b.frame, *b))
        .collect()
}

fn centre(b: &GtBox) -> f64 {
    b.x as f64 + b.w as f64 / 2.0
}

#[test]
fn walkers_stand_still_limbs_included_then_go_on_or_back() {
    let (n, h, w) = (240, 120, 160);
    let s = scene(SceneName::StopAndGo, n, h, w, 2).unwrap();
    let sp = spec(SceneName::StopAndGo);
    for (j, a) in sp.actors.iter().enumerate() {
        let stop = a.path.stop.unwrap();
        let (t0, t1) = (stop.start.ceil() as usize, stop.start + stop.frames);
        let id = 1 + j as u32;
        let boxes = track(&s, id);
        // While it stands, every pixel of its silhouette stays where it is: the labels of
        // the frames of the stop are identical (no gait).
        let label_frame = |t: usize| {
            s.labels
                .index_axis(ndarray::Axis(0), t)
                .iter()
                .map(|&l| l == id)
                .collect::<Vec<bool>>()
        };
        let first = label_frame(t0);
        assert!(first.iter().filter(|&&v| v).count() > 20, "actor {j}");
        for t in t0 + 1..(t1 as usize).min(n) {
            assert_eq!(label_frame(t), first, "actor {j} moved in frame {t}");
        }
        // It moved before and moves after.
        let before = centre(&boxes[&(t0 - 20)]);
        let at = centre(&boxes[&t0]);
        assert!((at - before).abs() > 5.0, "actor {j}: {before} -> {at}");
        let after_t = t1 as usize + 20;
        let after = centre(&boxes[&after_t]);
        assert!((after - at).abs() > 5.0, "actor {j}: {at} -> {after}");
        // Walking on keeps the direction; turning back reverses it.
        let same_way = (at - before).signum() == (after - at).signum();
        assert_eq!(same_way, !stop.back, "actor {j}");
    }
    // Exactly one walker turns back, and stops last 60 to 150 frames.
    assert_eq!(
        sp.actors
            .iter()
            .filter(|a| a.path.stop.unwrap().back)
            .count(),
        1
    );
    for a in &sp.actors {
        let f = a.path.stop.unwrap().frames;
        assert!((60.0..=150.0).contains(&f), "{f}");
    }
}

#[test]
fn the_third_walker_stands_next_to_the_first() {
    let (n, h, w) = (120, 240, 320);
    let s = scene(SceneName::StopAndGo, n, h, w, 0).unwrap();
    // Frame 80: both stand; their boxes are a few pixels apart and overlap in rows.
    let (a, c) = (track(&s, 1)[&80], track(&s, 3)[&80]);
    let gap = a.x as i64 - (c.x + c.w) as i64;
    assert!((0..=4).contains(&gap), "gap {gap}: {a:?} {c:?}");
    assert!(a.y < c.y + c.h && c.y < a.y + a.h);
}
