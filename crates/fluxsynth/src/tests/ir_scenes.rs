//! Tests of the scenes made for the IR conditions: `noisy` (sensor noise and column
//! pattern) and `cold` (a torso at the ground's temperature, a walker colder than the
//! ground, a fading contrast).

use std::collections::BTreeSet;

use super::{assert_boxes_are_the_extents, flat, renders};
use crate::scenes::{self, spec};
use crate::{
    layout, scene, scene_background, ObjectClass, Scene, SceneName, IR_FPN_SIGMA,
    NOISY_IR_FPN_SIGMA, NOISY_IR_NOISE_SIGMA, REF_HEIGHT, REF_WIDTH,
};

/// Pixels (indices within a frame) that no object, halo or shadow touches in any frame:
/// where the scene equals its background-only render (same noise) throughout.
fn static_pixels(s: &Scene, bg: &Scene) -> Vec<usize> {
    let (n, h, w) = s.ir.dim();
    let (f, g) = (flat(s), flat(bg));
    let same = |k: usize| f.ir[k] == g.ir[k] && f.rgb[3 * k..3 * k + 3] == g.rgb[3 * k..3 * k + 3];
    (0..h * w)
        .filter(|&i| (0..n).all(|t| same(t * h * w + i)))
        .collect()
}

/// Per column: the mean over rows and frames `frames` of the IR minus the static
/// background before noise, i.e. the column's fixed-pattern offset plus averaged noise.
fn column_offsets(s: &Scene, frames: std::ops::Range<usize>) -> Vec<f64> {
    let (_, h, w) = s.ir.dim();
    let pre = layout::background(h, w).ir;
    let ir = flat(s).ir;
    let count = (frames.len() * h) as f64;
    (0..w)
        .map(|c| {
            let sum: f64 = frames
                .clone()
                .flat_map(|t| (0..h).map(move |r| (t, r)))
                .map(|(t, r)| f64::from(ir[(t * h + r) * w + c]) - f64::from(pre[r * w + c]))
                .sum();
            sum / count
        })
        .collect()
}

fn std_dev(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn noisy_has_the_stated_noise_and_a_static_column_pattern() {
    let r = renders(SceneName::Noisy);
    let (s, bg) = (&r.full, &r.background);
    let (n, h, w) = s.ir.dim();
    let px = static_pixels(s, bg);
    assert!(px.len() > h * w / 2, "{} static pixels", px.len());
    // Temporal standard deviation of the static pixels: the per-frame noise alone (the
    // column pattern is constant, so it does not count).
    let ir = flat(s).ir;
    let var = px
        .iter()
        .map(|&i| {
            let v: Vec<f64> = (0..n).map(|t| f64::from(ir[t * h * w + i])).collect();
            std_dev(&v).powi(2) * n as f64 / (n - 1) as f64
        })
        .sum::<f64>()
        / px.len() as f64;
    let sigma = var.sqrt();
    assert!(
        (sigma - NOISY_IR_NOISE_SIGMA).abs() < 0.15 * NOISY_IR_NOISE_SIGMA,
        "temporal sigma {sigma}"
    );
    // Column means differ by the fixed pattern: about 4 grey levels across columns, the
    // same in both halves of the sequence, and four times the other scenes' pattern.
    let first = column_offsets(bg, 0..n / 2);
    let second = column_offsets(bg, n / 2..n);
    let spread = std_dev(&first);
    assert!(
        (spread - NOISY_IR_FPN_SIGMA).abs() < 0.2 * NOISY_IR_FPN_SIGMA,
        "column pattern sigma {spread}"
    );
    for (c, (a, b)) in first.iter().zip(&second).enumerate() {
        assert!((a - b).abs() < 0.8, "column {c}: {a} then {b}");
    }
    let normal = column_offsets(&renders(SceneName::Crossing).background, 0..n);
    let spread_normal = std_dev(&normal);
    assert!(
        (spread_normal - IR_FPN_SIGMA).abs() < 0.3 * IR_FPN_SIGMA,
        "crossing's column pattern sigma {spread_normal}"
    );
    for (c, (a, b)) in first.iter().zip(&normal).enumerate() {
        assert!((a - 4.0 * b).abs() < 1.0, "column {c}: {a} vs 4 x {b}");
    }
}

/// Mean of `full - background` IR (signed, absolute) and mean absolute RGB difference
/// over the pixels of `id` in frame `t` that `keep` accepts (given the pixel's centre in
/// reference coordinates), and their count.
fn region_contrast(
    s: &Scene,
    bg: &Scene,
    t: usize,
    id: u32,
    keep: impl Fn(f64, f64) -> bool,
) -> (f64, f64, f64, usize) {
    let (_, h, w) = s.ir.dim();
    let (f, g) = (flat(s), flat(bg));
    let (sx, sy) = (w as f64 / REF_WIDTH, h as f64 / REF_HEIGHT);
    let mut acc = [0.0; 3];
    let mut count = 0;
    for (i, &label) in f.labels.iter().enumerate().skip(t * h * w).take(h * w) {
        let (y, x) = ((i / w % h) as f64 + 0.5, (i % w) as f64 + 0.5);
        if label != id || !keep(x / sx, y / sy) {
            continue;
        }
        let d = f64::from(f.ir[i]) - f64::from(g.ir[i]);
        let dc: f64 = (0..3)
            .map(|c| (f64::from(f.rgb[3 * i + c]) - f64::from(g.rgb[3 * i + c])).abs())
            .sum();
        acc = [acc[0] + d, acc[1] + d.abs(), acc[2] + dc / 3.0];
        count += 1;
    }
    let m = count.max(1) as f64;
    (acc[0] / m, acc[1] / m, acc[2] / m, count)
}

#[test]
fn cold_walkers_are_split_inverted_and_fading_in_ir_and_plain_in_colour() {
    let (n, h, w, seed) = (120, 120, 160, 3);
    let s = scene(SceneName::Cold, n, h, w, seed).unwrap();
    let bg = scene_background(SceneName::Cold, n, h, w, seed).unwrap();
    let sp = spec(SceneName::Cold);
    let body = |t: usize, id: u32| {
        scenes::bodies(&sp, t, seed)
            .into_iter()
            .find(|b| b.id == id)
            .unwrap()
    };
    let all = |_: f64, _: f64| true;
    let (mut torso, mut torso_abs, mut limbs, mut frames) = (0.0, 0.0, 0.0, 0);
    let mut before = Vec::new();
    let mut during = Vec::new();
    for t in 0..n {
        // Person 1: the torso (and the arms over it) at the sidewalk's temperature; head
        // and legs warm. Torso pixels away from its outline and not under the head.
        let b = body(t, 1);
        let (tor, head) = (b.parts[2].shape, b.parts[5].shape);
        let in_torso = |x: f64, y: f64| tor.sdf(x, y) < -0.5 && head.sdf(x, y) > 0.5;
        let (d, a, _, k) = region_contrast(&s, &bg, t, 1, in_torso);
        let (l, ..) = region_contrast(&s, &bg, t, 1, |x, y| y > b.foot - 13.0 && !in_torso(x, y));
        if k >= 4 {
            (torso, torso_abs, limbs, frames) = (torso + d, torso_abs + a, limbs + l, frames + 1);
        }
        // Person 2: colder than its background.
        let (d, _, _, k) = region_contrast(&s, &bg, t, 2, all);
        if k > 0 {
            assert!(
                d < -10.0,
                "frame {t}: person 2 is {d:.1} off its background"
            );
        }
        // Person 3: full contrast before the fade, at most a tenth of it during.
        let (_, a, _, k) = region_contrast(&s, &bg, t, 3, all);
        if k > 0 && t <= 32 {
            before.push(a);
        } else if k > 0 && (40..=100).contains(&t) {
            during.push(a);
        }
        // Everyone shows plainly in colour.
        for id in 1..=3 {
            let (_, _, c, k) = region_contrast(&s, &bg, t, id, all);
            assert!(k == 0 || c > 30.0, "frame {t}: id {id} RGB contrast {c:.1}");
        }
    }
    assert!(frames > 100, "person 1's torso seen in {frames} frames");
    let (torso, torso_abs, limbs) = (
        torso / frames as f64,
        torso_abs / frames as f64,
        limbs / frames as f64,
    );
    assert!(
        torso.abs() < 1.0 && torso_abs < 2.0,
        "torso {torso:.2} (|.| {torso_abs:.2})"
    );
    assert!(limbs > 15.0, "person 1's legs only {limbs:.1} warmer");
    assert!(
        before.len() > 15 && during.len() == 61,
        "{} {}",
        before.len(),
        during.len()
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (b, d) = (mean(&before), mean(&during));
    assert!(
        b > 20.0 && d <= 0.1 * b,
        "person 3: contrast {b:.1} before, {d:.1} during"
    );
}

#[test]
fn the_ir_scenes_have_boxes_for_everyone_in_view_at_any_size() {
    for name in [SceneName::Noisy, SceneName::Cold] {
        let s = scene(name, 120, 72, 96, 5).unwrap();
        assert_boxes_are_the_extents(name, &s);
        // Each of the three walkers is in view from frame 15 to the end, with a box in
        // every one of those frames.
        for id in 1..=3 {
            let frames: BTreeSet<usize> = s
                .boxes
                .iter()
                .filter(|b| b.id == id && b.class == ObjectClass::Person)
                .map(|b| b.frame)
                .collect();
            assert!((15..120).all(|t| frames.contains(&t)), "{name} id {id}");
        }
        // At 640 x 480 the same walkers, twice the size of 320 x 240's.
        let big = scene(name, 2, 480, 640, 5).unwrap();
        let small = scene(name, 2, 240, 320, 5).unwrap();
        assert_boxes_are_the_extents(name, &big);
        for id in 1..=2 {
            let find = |s: &Scene| *s.boxes.iter().find(|b| b.frame == 1 && b.id == id).unwrap();
            let (b, m) = (find(&big), find(&small));
            assert!(
                (b.x as f64 / 2.0 - m.x as f64).abs() <= 1.0,
                "{name}: {b:?} {m:?}"
            );
            assert!(
                (b.h as f64 / 2.0 - m.h as f64).abs() <= 1.0,
                "{name}: {b:?} {m:?}"
            );
        }
    }
}

#[test]
fn the_ir_scenes_are_deterministic_per_seed() {
    for name in [SceneName::Noisy, SceneName::Cold] {
        let a = scene(name, 6, 72, 96, 7).unwrap();
        assert_eq!(a, scene(name, 6, 72, 96, 7).unwrap(), "{name}");
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        assert_eq!(a, pool.install(|| scene(name, 6, 72, 96, 7).unwrap()));
        let c = scene(name, 6, 72, 96, 8).unwrap();
        let differ = a.ir.iter().zip(&c.ir).filter(|(p, q)| p != q).count();
        assert!(differ > a.ir.len() / 2, "{name}: {differ} IR pixels differ");
        assert_eq!(a.labels, c.labels, "{name}: the seed moved someone");
    }
}

#[test]
fn the_fade_scales_with_the_sequence() {
    let Some(f) = spec(SceneName::Cold).fade else {
        panic!("the cold scene fades")
    };
    for (t, g) in [
        (0, 1.0),
        (32, 1.0),
        (36, 0.525),
        (40, 0.05),
        (100, 0.05),
        (108, 1.0),
    ] {
        assert!(
            (f.gain(t, 120) - g).abs() < 1e-9,
            "frame {t}: {}",
            f.gain(t, 120)
        );
    }
    assert!((f.gain(80, 240) - 0.05).abs() < 1e-9 && (f.gain(200, 240) - 0.05).abs() < 1e-9);
    assert!((f.gain(60, 240) - 1.0).abs() < 1e-9);
    assert!(spec(SceneName::Noisy).fade.is_none());
}
