//! Tests of the generator as a whole: determinism, ground truth, what each scene shows.

use super::scenes::{spec, Camouflage, Look};
use super::*;
use std::collections::{BTreeMap, BTreeSet};

use std::sync::OnceLock;

mod ir_scenes;
mod stop_scene;

const T: usize = 100;
const H: usize = 72;
const W: usize = 96;

fn render_with(name: SceneName, n: usize, h: usize, w: usize, layers: render::Layers) -> Scene {
    render_scene(name, n, h, w, 3, layers).unwrap()
}

/// The renders several tests share, made once per scene (T x H x W, seed 3).
struct Renders {
    full: Scene,
    background: Scene,
    no_shadows: Scene,
}

fn renders(name: SceneName) -> &'static Renders {
    static CACHE: [OnceLock<Renders>; SceneName::ALL.len()] =
        [const { OnceLock::new() }; SceneName::ALL.len()];
    let i = SceneName::ALL.iter().position(|&n| n == name).unwrap();
    CACHE[i].get_or_init(|| {
        let all = render::Layers::ALL;
        Renders {
            full: render_with(name, T, H, W, all),
            background: scene_background(name, T, H, W, 3).unwrap(),
            no_shadows: render_with(
                name,
                T,
                H,
                W,
                render::Layers {
                    shadows: false,
                    ..all
                },
            ),
        }
    })
}

/// The actor an id belongs to.
fn actor_of(name: SceneName, id: u32) -> usize {
    (id as usize - 1) % spec(name).actors.len()
}

#[test]
fn names_round_trip_and_bad_names_list_the_valid_ones() {
    for n in SceneName::ALL {
        assert_eq!(n.to_string().parse::<SceneName>(), Ok(n));
        assert!(!n.description().is_empty());
    }
    assert_eq!(SceneName::default(), SceneName::Crossing);
    let Err(e @ Error::UnknownScene { .. }) = "Crossing ".parse::<SceneName>() else {
        panic!("a bad name parses")
    };
    let msg = e.to_string();
    for n in SceneName::ALL {
        assert!(msg.contains(n.as_str()), "{msg}");
    }
}

#[test]
fn bad_arguments_are_typed_errors() {
    let bad = [
        (0, 48, 64, "n_frames"),
        (1, 48, 63, "too small"),
        (1, 47, 64, "too small"),
        (1, 48, MAX_SIDE + 1, "too large"),
        (5000, 4000, 4000, "limit"),
        (usize::MAX, 4096, 4096, "limit"),
    ];
    for (n, h, w, needle) in bad {
        match scene(SceneName::Crossing, n, h, w, 0) {
            Err(e) => assert!(e.to_string().contains(needle), "{e}"),
            other => panic!("{n}x{h}x{w}: {:?}", other.map(|s| s.ir.dim())),
        }
    }
    assert!(scene(SceneName::Traffic, 1, 48, 64, 0).is_ok());
}

#[test]
fn deterministic_for_a_seed_and_seeds_differ() {
    let a = scene(SceneName::Crossing, 6, 72, 96, 7).unwrap();
    let b = scene(SceneName::Crossing, 6, 72, 96, 7).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.ir.dim(), (6, 72, 96));
    assert_eq!(a.rgb.dim(), (6, 72, 96, 3));
    assert_eq!(a.labels.dim(), (6, 72, 96));
    assert_eq!(a.cdnet.dim(), (6, 72, 96));
    assert_eq!(a.hot_spots.dim(), (72, 96));
    let c = scene(SceneName::Crossing, 6, 72, 96, 8).unwrap();
    let differ = |x: &Array3<u8>, y: &Array3<u8>| x.iter().zip(y).filter(|(p, q)| p != q).count();
    assert!(differ(&a.ir, &c.ir) > a.ir.len() / 2);
    let rgb_differ = a.rgb.iter().zip(&c.rgb).filter(|(p, q)| p != q).count();
    assert!(rgb_differ > a.rgb.len() / 3);
    // The paths, and hence the labels, do not depend on the seed.
    assert_eq!(a.labels, c.labels);
    // The same frames whatever the thread count.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let d = pool.install(|| scene(SceneName::Crossing, 6, 72, 96, 7).unwrap());
    assert_eq!(a, d);
}

/// Per object: mean absolute IR and RGB difference from the background-only render
/// over its pixels, and the fraction of its pixels that differ in IR / RGB.
struct Contrast {
    ir_mean: f64,
    rgb_mean: f64,
    ir_differs: f64,
    rgb_differs: f64,
}

/// Flat row-major views of a scene's arrays (fast in debug builds).
struct Flat<'a> {
    ir: &'a [u8],
    rgb: &'a [u8],
    labels: &'a [u32],
    cdnet: &'a [u8],
}

fn flat(s: &Scene) -> Flat<'_> {
    Flat {
        ir: s.ir.as_slice().unwrap(),
        rgb: s.rgb.as_slice().unwrap(),
        labels: s.labels.as_slice().unwrap(),
        cdnet: s.cdnet.as_slice().unwrap(),
    }
}

fn contrasts(s: &Scene, bg: &Scene) -> BTreeMap<u32, Contrast> {
    let (s, bg) = (flat(s), flat(bg));
    let mut acc: BTreeMap<u32, [f64; 5]> = BTreeMap::new();
    for (i, &id) in s.labels.iter().enumerate() {
        if id == 0 {
            continue;
        }
        let a = acc.entry(id).or_default();
        let di = (f64::from(s.ir[i]) - f64::from(bg.ir[i])).abs();
        let rgb = |v: &[u8], c: usize| f64::from(v[3 * i + c]);
        let dc: f64 = (0..3)
            .map(|c| (rgb(s.rgb, c) - rgb(bg.rgb, c)).abs())
            .sum::<f64>()
            / 3.0;
        a[0] += di;
        a[1] += dc;
        a[2] += f64::from(u8::from(di > 0.0));
        a[3] += f64::from(u8::from(dc > 0.0));
        a[4] += 1.0;
    }
    acc.into_iter()
        .map(|(id, a)| {
            let n = a[4];
            (
                id,
                Contrast {
                    ir_mean: a[0] / n,
                    rgb_mean: a[1] / n,
                    ir_differs: a[2] / n,
                    rgb_differs: a[3] / n,
                },
            )
        })
        .collect()
}

#[test]
fn objects_show_in_the_modality_that_should_show_them() {
    for name in SceneName::ALL {
        let (s, bg) = (&renders(name).full, &renders(name).background);
        assert!(bg.labels.iter().all(|&l| l == 0) && bg.boxes.is_empty());
        let c = contrasts(s, bg);
        assert!(!c.is_empty(), "{name}: no objects");
        for (id, c) in c {
            let camo = match spec(name).actors[actor_of(name, id)].look {
                Look::Person(p) => p.camouflage,
                Look::Vehicle(_) => Camouflage::None,
            };
            let what = format!(
                "{name} id {id} ({camo:?}): IR {:.1} ({:.2}), RGB {:.1} ({:.2})",
                c.ir_mean, c.ir_differs, c.rgb_mean, c.rgb_differs
            );
            match camo {
                Camouflage::None => {
                    assert!(c.ir_mean > 12.0 && c.ir_differs > 0.9, "{what}");
                    assert!(c.rgb_differs > 0.9, "{what}");
                }
                Camouflage::IrFaint => {
                    assert!(c.ir_mean < 1.5 * IR_NOISE_SIGMA, "{what}");
                    assert!(c.rgb_mean > 40.0 && c.rgb_differs > 0.95, "{what}");
                }
                Camouflage::ColourMatched => {
                    assert!(c.ir_mean > 15.0 && c.ir_differs > 0.9, "{what}");
                    assert!(c.rgb_mean < 15.0, "{what}");
                }
                // Modest IR contrast: visible, but not as clearly as a warm walker.
                Camouflage::IrLow => {
                    assert!(c.ir_mean > 4.0 && c.ir_mean < 16.0, "{what}");
                    assert!(c.ir_differs > 0.8 && c.rgb_differs > 0.9, "{what}");
                }
                // Split, inverted or fading in IR (checked by the cold scene's test);
                // plain in colour.
                Camouflage::IrIrregular => {
                    assert!(c.rgb_mean > 30.0 && c.rgb_differs > 0.9, "{what}");
                }
            }
        }
    }
}

#[test]
fn camouflage_has_both_kinds() {
    let kinds: BTreeSet<String> = spec(SceneName::Camouflage)
        .actors
        .iter()
        .filter_map(|a| match a.look {
            Look::Person(p) => Some(format!("{:?}", p.camouflage)),
            Look::Vehicle(_) => None,
        })
        .collect();
    assert!(kinds.contains("IrFaint") && kinds.contains("ColourMatched"));
}

#[test]
fn shadows_change_rgb_only_and_are_never_objects() {
    for name in SceneName::ALL {
        let (s, no_shadow) = (&renders(name).full, &renders(name).no_shadows);
        assert_eq!(s.ir, no_shadow.ir, "{name}: shadows changed the IR");
        assert_eq!(s.labels, no_shadow.labels);
        let (f, g) = (flat(s), flat(no_shadow));
        let mut n_shadow = 0;
        for (i, &code) in f.cdnet.iter().enumerate() {
            let rgb_differs = f.rgb[3 * i..3 * i + 3] != g.rgb[3 * i..3 * i + 3];
            if code == CDNET_SHADOW {
                n_shadow += 1;
                assert_eq!(f.labels[i], 0);
                assert!(rgb_differs, "{name} pixel {i}: shadow invisible");
            } else if rgb_differs {
                assert_eq!(code, CDNET_BOUNDARY, "{name} pixel {i}");
            }
        }
        let has_sun = spec(name).sun.is_some();
        assert_eq!(n_shadow > 0, has_sun, "{name}: {n_shadow} shadow pixels");
        if name == SceneName::Shadows {
            // Long shadows: more than a fifth of the objects' own area at this small
            // size, where the boundary band takes a large share of them.
            let objects = s.labels.iter().filter(|&&l| l != 0).count();
            assert!(
                n_shadow * 5 > objects,
                "{n_shadow} shadow, {objects} object pixels"
            );
        }
    }
}

#[test]
fn the_cloud_darkens_much_of_the_frame_in_rgb_only() {
    let s = &renders(SceneName::Shadows).full;
    let clear = &render_with(
        SceneName::Shadows,
        T,
        H,
        W,
        render::Layers {
            cloud: false,
            ..render::Layers::ALL
        },
    );
    assert_eq!(s.ir, clear.ir);
    assert_eq!(s.cdnet, clear.cdnet, "the cloud shadow is background");
    let t = T - 1;
    let darker = (0..H)
        .flat_map(|y| (0..W).map(move |x| (y, x)))
        .filter(|&(y, x)| {
            let sum = |v: &Array4<u8>| (0..3).map(|c| u32::from(v[[t, y, x, c]])).sum::<u32>();
            sum(&s.rgb) + 30 < sum(&clear.rgb)
        })
        .count();
    assert!(
        darker > H * W / 3,
        "the cloud darkens {darker} pixels of frame {t}"
    );
}

#[test]
fn labels_cdnet_and_boxes_agree() {
    for name in SceneName::ALL {
        let s = &renders(name).full;
        let (_, h, w) = s.labels.dim();
        let f = flat(s);
        let fg = |i: usize| f.labels[i] != 0;
        for (i, &code) in f.cdnet.iter().enumerate() {
            let (t, y, x) = (i / (h * w), i / w % h, i % w);
            let me = fg(i);
            let band = (y > 0 && fg(i - w) != me)
                || (y + 1 < h && fg(i + w) != me)
                || (x > 0 && fg(i - 1) != me)
                || (x + 1 < w && fg(i + 1) != me);
            let want = if band {
                vec![CDNET_BOUNDARY]
            } else if me {
                vec![CDNET_OBJECT]
            } else {
                vec![CDNET_BACKGROUND, CDNET_SHADOW]
            };
            assert!(
                want.contains(&code),
                "{name} frame {t} ({x}, {y}): code {code}"
            );
        }
        assert_boxes_are_the_extents(name, s);
    }
}

/// The boxes are exactly the extents of each id's pixels, one per id and frame, in order,
/// with the actor's class.
fn assert_boxes_are_the_extents(name: SceneName, s: &Scene) {
    let (n, h, w) = s.labels.dim();
    let f = flat(s);
    let mut extents: BTreeMap<(usize, u32), [usize; 5]> = BTreeMap::new();
    for (i, &id) in f.labels.iter().enumerate() {
        let (t, y, x) = (i / (h * w), i / w % h, i % w);
        if id != 0 {
            let e = extents.entry((t, id)).or_insert([x, y, x, y, 0]);
            *e = [e[0].min(x), e[1].min(y), e[2].max(x), e[3].max(y), e[4] + 1];
        }
    }
    assert_eq!(s.boxes.len(), extents.len(), "{name}");
    let mut prev = (0, 0);
    for b in &s.boxes {
        assert!(
            (b.frame, b.id) > prev || prev == (0, 0),
            "{name}: boxes out of order"
        );
        prev = (b.frame, b.id);
        let e = extents[&(b.frame, b.id)];
        assert_eq!(
            (b.x, b.y, b.x + b.w - 1, b.y + b.h - 1),
            (e[0], e[1], e[2], e[3])
        );
        assert!(b.visibility > 0.0 && b.visibility <= 1.0);
        assert!(b.frame < n);
        let kind = match spec(name).actors[actor_of(name, b.id)].look {
            Look::Person(_) => ObjectClass::Person,
            Look::Vehicle(_) => ObjectClass::Vehicle,
        };
        assert_eq!(b.class, kind);
    }
}

#[test]
fn crossing_walkers_overlap_occlude_and_separate() {
    let s = scene(SceneName::Crossing, T, 120, 160, 0).unwrap();
    let find = |t: usize, id: u32| s.boxes.iter().find(|b| b.frame == t && b.id == id).copied();
    let overlap = |a: GtBox, b: GtBox| {
        a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h
    };
    let mut first_overlap = None;
    let mut last_overlap = None;
    let mut min_vis: f32 = 1.0;
    for t in 0..T {
        let (Some(a), Some(b)) = (find(t, 1), find(t, 2)) else {
            continue;
        };
        min_vis = min_vis.min(a.visibility.min(b.visibility));
        if overlap(a, b) {
            first_overlap.get_or_insert(t);
            last_overlap = Some(t);
        }
    }
    let (Some(f), Some(l)) = (first_overlap, last_overlap) else {
        panic!("the walkers never overlap")
    };
    assert!(f > 20 && l < 100, "overlap in frames {f}..={l}");
    assert!(min_vis < 0.6, "no real occlusion: visibility >= {min_vis}");
    // Apart before and after.
    assert!(!overlap(find(0, 1).unwrap(), find(0, 2).unwrap()));
    assert!(!overlap(find(T - 1, 1).unwrap(), find(T - 1, 2).unwrap()));
    // The nearer walker (id 1, lower on the ground) is the one in front.
    let mid = (f + l) / 2;
    assert!(find(mid, 1).unwrap().visibility > 0.95);
    // The third person is there too.
    assert!(find(0, 3).is_some());
}

#[test]
fn side_by_side_walkers_start_as_one_blob_and_separate() {
    let s = scene(SceneName::SideBySide, 120, 120, 160, 0).unwrap();
    let touching = |t: usize| -> bool {
        // Some pixel of id 1 has an 8-neighbour of id 2.
        let lab = s.labels.index_axis(Axis(0), t);
        let (h, w) = lab.dim();
        (1..h - 1).any(|y| {
            (1..w - 1).any(|x| {
                lab[[y, x]] == 1
                    && (y - 1..=y + 1).any(|yy| (x - 1..=x + 1).any(|xx| lab[[yy, xx]] == 2))
            })
        })
    };
    for t in [0, 20, 45] {
        assert!(touching(t), "frame {t}: apart already");
    }
    let gap = |t: usize| {
        let a = s.boxes.iter().find(|b| b.frame == t && b.id == 1).unwrap();
        let b = s.boxes.iter().find(|b| b.frame == t && b.id == 2).unwrap();
        let dx = (b.x as i64 - (a.x + a.w) as i64).max(a.x as i64 - (b.x + b.w) as i64);
        let dy = (b.y as i64 - (a.y + a.h) as i64).max(a.y as i64 - (b.y + b.h) as i64);
        dx.max(dy)
    };
    assert!(gap(119) >= 3, "still together at the end: gap {}", gap(119));
}

#[test]
fn objects_enter_and_leave_through_the_borders() {
    // Long enough for several cycles of every actor.
    let (n, h, w) = (300, 48, 64);
    for name in SceneName::ALL {
        let s = scene(name, n, h, w, 1).unwrap();
        let mut first: BTreeMap<u32, GtBox> = BTreeMap::new();
        let mut last: BTreeMap<u32, GtBox> = BTreeMap::new();
        for b in &s.boxes {
            first.entry(b.id).or_insert(*b);
            last.insert(b.id, *b);
        }
        let at_border = |b: &GtBox| b.x == 0 || b.y == 0 || b.x + b.w == w || b.y + b.h == h;
        for (id, b) in &first {
            assert!(
                b.frame == 0 || at_border(b),
                "{name}: id {id} appears at {b:?}"
            );
        }
        for (id, b) in &last {
            assert!(
                b.frame == n - 1 || at_border(b),
                "{name}: id {id} vanishes at {b:?}"
            );
        }
        let actors: BTreeSet<usize> = first.keys().map(|&id| actor_of(name, id)).collect();
        assert_eq!(actors.len(), spec(name).actors.len(), "{name}");
        assert!(first.len() > actors.len(), "{name}: nobody comes back");
    }
}

/// The frames `tau` (relative to its path's origin) in which an actor can change a
/// pixel, sampled every frame over `[-4 period, 2 period]`.
fn alive(name: SceneName, j: usize) -> (f64, f64) {
    let sp = spec(name);
    let a = sp.actors[j];
    let p = a.period as i64;
    let taus: Vec<f64> = (-4 * p..2 * p)
        .map(|t| t as f64)
        .filter(|&tau| {
            a.body(tau, 1, 0, j, 0)
                .reach(sp.sun)
                .intersects(scenes::FRAME)
        })
        .collect();
    (taus[0], taus[taus.len() - 1])
}

#[test]
fn every_instance_is_gone_before_its_next_cycle_is_due() {
    // The renderer looks at cycles k >= t / period only (and at most 3 ahead), which
    // is right when every path crosses the frame within one period.
    for name in SceneName::ALL {
        for (j, a) in spec(name).actors.iter().enumerate() {
            let (enter, exit) = alive(name, j);
            let p = a.period as f64;
            assert!(
                exit < p,
                "{name} actor {j}: still in view {exit} > period {p}"
            );
            assert!(enter > -3.0 * p, "{name} actor {j}: enters at {enter}");
            assert!(enter > -4.0 * p + 1.0 && exit < 2.0 * p - 1.0);
        }
    }
}

#[test]
fn vehicles_in_one_lane_never_overlap() {
    // Two full cycles of the longest period, in reference coordinates.
    let sp = spec(SceneName::Traffic);
    let longest = sp.actors.iter().map(|a| a.period).max().unwrap();
    for t in 0..2 * longest + 100 {
        let cars: Vec<scenes::Body> = scenes::bodies(&sp, t, 0)
            .into_iter()
            .filter(|b| b.class == ObjectClass::Vehicle && b.bounds.intersects(scenes::FRAME))
            .collect();
        for (i, a) in cars.iter().enumerate() {
            for b in &cars[i + 1..] {
                let same_lane = (a.foot - b.foot).abs() < 1.0;
                let apart = a.bounds.x1 <= b.bounds.x0 || b.bounds.x1 <= a.bounds.x0;
                assert!(
                    !same_lane || apart,
                    "frame {t}: ids {} and {} collide",
                    a.id,
                    b.id
                );
            }
        }
    }
}

#[test]
fn sizes_and_speeds_scale_with_the_frame() {
    let big = scene(SceneName::Crossing, 1, 240, 320, 0).unwrap();
    let small = scene(SceneName::Crossing, 60, 120, 160, 0).unwrap();
    let find = |s: &Scene, t: usize| *s.boxes.iter().find(|b| b.frame == t && b.id == 1).unwrap();
    let (b, s) = (find(&big, 0), find(&small, 0));
    assert!((b.x as f64 / 2.0 - s.x as f64).abs() <= 1.0, "{b:?} {s:?}");
    assert!((b.h as f64 / 2.0 - s.h as f64).abs() <= 1.0, "{b:?} {s:?}");
    // Walker 1 makes 1.1 px/frame at 320 wide, 0.55 at 160.
    let centre = |t| {
        let b = find(&small, t);
        b.x as f64 + b.w as f64 / 2.0
    };
    let speed = (centre(59) - centre(0)) / 59.0;
    assert!((speed - 0.55).abs() < 0.05, "{speed} px/frame");
    // And walkers have a gait: their boxes change width.
    let widths: BTreeSet<usize> = small
        .boxes
        .iter()
        .filter(|b| b.id == 1)
        .map(|b| b.w)
        .collect();
    assert!(widths.len() >= 2, "box widths {widths:?}");
}

#[test]
fn every_scene_has_static_hot_spots_and_low_ir_snr() {
    for name in SceneName::ALL {
        let bg = scene_background(name, 3, 120, 160, 5).unwrap();
        let hot = bg.hot_spots.iter().filter(|&&h| h).count();
        assert!(hot > 50 && hot < 120 * 160 / 8, "{name}: {hot} hot pixels");
        // Frame-to-frame differences of the static background are noise only:
        // sigma * sqrt(2).
        let n = 120 * 160;
        let var: f64 = bg
            .ir
            .index_axis(Axis(0), 0)
            .iter()
            .zip(bg.ir.index_axis(Axis(0), 1).iter())
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).powi(2))
            .sum::<f64>()
            / n as f64;
        let sigma = (var / 2.0).sqrt();
        let want = spec(name).sensor.noise;
        assert!(
            (sigma - want).abs() < 0.3,
            "{name}: sigma {sigma}, want {want}"
        );
    }
}
