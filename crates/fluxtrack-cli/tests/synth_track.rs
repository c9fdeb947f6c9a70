//! End-to-end tests of `fluxtrack synth` and `fluxtrack track`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::fs;
use std::path::Path;
use std::process::Output;

use common::*;

/// Reads `DIR/gt/gt.txt` as rows of 9 numbers.
fn read_gt(path: &Path) -> Vec<[f64; 9]> {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 9, "{line}");
            v.try_into().unwrap()
        })
        .collect()
}

#[test]
fn synth_writes_a_mot_sequence_with_cdnet_masks() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("seq");
    let o = fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "8",
        "--size",
        "96x72",
        "--seed",
        "5",
    ]);
    assert_ok(&o);
    assert!(
        stdout(&o).contains("crossing: 8 frames of 96x72"),
        "{}",
        stdout(&o)
    );
    assert_eq!(names(&out), ["gt", "gt_masks", "ir", "rgb", "seqinfo.ini"]);
    let frames: Vec<String> = (1..=8).map(|i| format!("{i:06}.png")).collect();
    for sub in ["ir", "rgb", "gt_masks"] {
        assert_eq!(names(&out.join(sub)), frames, "{sub}");
    }
    let ir = image::open(out.join("ir/000001.png")).unwrap();
    assert_eq!(
        (ir.color(), ir.width(), ir.height()),
        (image::ColorType::L8, 96, 72)
    );
    let rgb = image::open(out.join("rgb/000001.png")).unwrap();
    assert_eq!(rgb.color(), image::ColorType::Rgb8);
    let rgb = rgb.into_rgb8();
    assert!(
        rgb.pixels().any(|p| p[0] != p[1] || p[1] != p[2]),
        "not in colour"
    );

    let gt = read_gt(&out.join("gt/gt.txt"));
    assert!(!gt.is_empty());
    let mut ids: Vec<u32> = gt.iter().map(|r| r[1] as u32).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids, [1, 2, 3]);
    for r in &gt {
        let [frame, _, x, y, w, h, conf, class, vis] = *r;
        assert!((1.0..=8.0).contains(&frame));
        assert!(x >= 0.0 && y >= 0.0 && w >= 1.0 && h >= 1.0);
        assert!(x + w <= 96.0 && y + h <= 72.0);
        assert_eq!((conf, class), (1.0, 1.0), "pedestrians only in crossing");
        assert!(vis > 0.0 && vis <= 1.0);
    }
    // Every object pixel of a mask lies in one of that frame's boxes.
    for frame in [1u32, 8] {
        let mask = read_mask(&out.join(format!("gt_masks/{frame:06}.png")));
        assert!(mask.pixels().all(|p| [0, 50, 170, 255].contains(&p[0])));
        let boxes: Vec<&[f64; 9]> = gt.iter().filter(|r| r[0] == f64::from(frame)).collect();
        assert_eq!(boxes.len(), 3);
        for (x, y, p) in mask.enumerate_pixels() {
            if p[0] == 255 {
                let (x, y) = (f64::from(x), f64::from(y));
                assert!(
                    boxes
                        .iter()
                        .any(|b| x >= b[2] && x < b[2] + b[4] && y >= b[3] && y < b[3] + b[5]),
                    "frame {frame}: object pixel ({x}, {y}) outside every box"
                );
            }
        }
    }
    let ini = fs::read_to_string(out.join("seqinfo.ini")).unwrap();
    for line in [
        "[Sequence]",
        "name=crossing",
        "imDir=ir",
        "frameRate=30",
        "seqLength=8",
        "imWidth=96",
        "imHeight=72",
        "imExt=.png",
    ] {
        assert!(ini.lines().any(|l| l == line), "{line} not in {ini}");
    }
    // The same arguments give the same files; a rerun replaces the sequence.
    let first = fs::read(out.join("ir/000004.png")).unwrap();
    assert_ok(&fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "8",
        "--size",
        "96x72",
        "--seed",
        "5",
    ]));
    assert_eq!(fs::read(out.join("ir/000004.png")).unwrap(), first);
    assert_eq!(names(&out), ["gt", "gt_masks", "ir", "rgb", "seqinfo.ini"]);
}

#[test]
fn synth_vehicles_are_mot_class_3() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("traffic");
    let o = fluxtrack(&[
        "synth",
        "traffic",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "4",
        "--size",
        "96x72",
    ]);
    assert_ok(&o);
    let classes: Vec<f64> = read_gt(&out.join("gt/gt.txt"))
        .iter()
        .map(|r| r[7])
        .collect();
    assert!(
        classes.contains(&3.0) && classes.contains(&1.0),
        "{classes:?}"
    );
}

#[test]
fn synth_rejects_bad_names_and_sizes_writing_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("seq");
    let o = fluxtrack(&["synth", "highway", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.starts_with("error: ") && err.contains("\"highway\""),
        "{err}"
    );
    for name in [
        "crossing",
        "side_by_side",
        "shadows",
        "camouflage",
        "traffic",
        "noisy",
        "cold",
        "stop_and_go",
    ] {
        assert!(err.contains(name), "{name} not listed: {err}");
    }
    assert!(!out.exists());
    let o = fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        out.to_str().unwrap(),
        "--size",
        "32x24",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("too small"), "{}", stderr(&o));
    let o = fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--frames"), "{}", stderr(&o));
    assert!(!out.exists());
    // An output path that is a file.
    let file = tmp.path().join("file");
    fs::write(&file, "x").unwrap();
    let o = fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        file.to_str().unwrap(),
        "--frames",
        "2",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("not a folder"), "{}", stderr(&o));
}

#[test]
fn synth_help_lists_the_options_and_scenes() {
    let o = fluxtrack(&["synth", "--help"]);
    assert_ok(&o);
    let help = stdout(&o);
    for word in [
        "--out",
        "--frames",
        "--size",
        "--seed",
        "--threads",
        "crossing",
        "traffic",
    ] {
        assert!(help.contains(word), "{word} missing from help");
    }
}

/// Writes the generated crossing scene (IR, RGB, ground truth) into `dir`.
fn synth_scene(dir: &Path, frames: u32) {
    let o = fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        dir.to_str().unwrap(),
        "--frames",
        &frames.to_string(),
    ]);
    assert_ok(&o);
}

fn track(ir: &Path, rgb: Option<&Path>, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "track".to_string(),
        "--ir".into(),
        ir.to_str().unwrap().into(),
        "--out".into(),
        out.to_str().unwrap().into(),
    ];
    if let Some(r) = rgb {
        args.push("--rgb".into());
        args.push(r.to_str().unwrap().into());
    }
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    fluxtrack(&refs)
}

#[test]
fn track_writes_masks_motion_tracks_events_and_overlays() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 90);
    let out = tmp.path().join("out");
    let o = track(
        &scene.join("ir"),
        Some(&scene.join("rgb")),
        &out,
        &["--overlays", "--threads", "2"],
    );
    assert_ok(&o);
    let summary = stdout(&o);
    for needle in [
        "90 frames",
        "segmentation",
        "tracking",
        "3 objects",
        "merges",
    ] {
        assert!(summary.contains(needle), "{needle:?} not in {summary}");
    }
    for sub in ["masks", "motion", "overlays"] {
        let files = names(&out.join(sub));
        assert_eq!(files.len(), 90, "{sub}");
        assert_eq!(files[0], "000001.png");
    }
    let overlay = image::open(out.join("overlays/000030.png")).unwrap();
    assert_eq!(overlay.color(), image::ColorType::Rgb8);
    // Every ground-truth person of a frame is matched by a track box with IoU >= 0.5, and
    // each ground-truth id is followed by a single track id throughout.
    let gt = mot_rows(&scene.join("gt/gt.txt"));
    let pred = mot_rows(&out.join("tracks.txt"));
    let iou = |a: &(u32, u32, f64, f64, f64, f64), b: &(u32, u32, f64, f64, f64, f64)| {
        let ix = (a.2 + a.4).min(b.2 + b.4) - a.2.max(b.2);
        let iy = (a.3 + a.5).min(b.3 + b.5) - a.3.max(b.3);
        let inter = ix.max(0.0) * iy.max(0.0);
        inter / (a.4 * a.5 + b.4 * b.5 - inter)
    };
    let mut matched = 0;
    let mut ids: std::collections::HashMap<u32, std::collections::HashMap<u32, usize>> =
        Default::default();
    for g in &gt {
        let best = pred
            .iter()
            .filter(|p| p.0 == g.0)
            .max_by(|a, b| iou(g, a).total_cmp(&iou(g, b)))
            .filter(|p| iou(g, p) >= 0.5);
        if let Some(p) = best {
            matched += 1;
            *ids.entry(g.1).or_default().entry(p.1).or_default() += 1;
        }
    }
    assert!(
        matched as f64 >= 0.95 * gt.len() as f64,
        "{matched} of {}",
        gt.len()
    );
    // Each person is followed by one track id (the best-overlap box may belong to the
    // other member for a frame or two of the occlusion), a different one for each person.
    let mut majors = Vec::new();
    for counts in ids.values() {
        let total: usize = counts.values().sum();
        let (&major, &n) = counts.iter().max_by_key(|(_, &n)| n).unwrap();
        assert!(n as f64 >= 0.95 * total as f64, "{ids:?}");
        majors.push(major);
    }
    majors.sort_unstable();
    majors.dedup();
    assert_eq!(majors.len(), ids.len(), "{ids:?}");
    let events = fs::read_to_string(out.join("events.json")).unwrap();
    assert!(events.contains("\"kind\": \"merge\""), "{events}");
    assert!(events.contains("\"kind\": \"split\""), "{events}");
    assert!(events.contains("\"image\": \"000001\""), "{events}");
}

#[test]
fn track_without_rgb_works() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 30);
    let out = tmp.path().join("out");
    assert_ok(&track(&scene.join("ir"), None, &out, &[]));
    assert_eq!(names(&out.join("masks")).len(), 30);
    assert!(!out.join("overlays").exists());
}

#[test]
fn track_rejects_bad_pairs_and_configs_leaving_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 12);
    // One RGB frame fewer than IR.
    let rgb = tmp.path().join("rgb_short");
    fs::create_dir_all(&rgb).unwrap();
    for name in names(&scene.join("rgb")).iter().take(11) {
        fs::copy(scene.join("rgb").join(name), rgb.join(name)).unwrap();
    }
    let out = tmp.path().join("out");
    let o = track(&scene.join("ir"), Some(&rgb), &out, &[]);
    assert_fails(&o, &out, &["12 frames", "11", "counts"]);
    assert!(!out.join("masks").exists());
    // RGB frames of another size.
    let small = tmp.path().join("rgb_small");
    write_frames(&small, 12, |i| format!("{i:06}.png"));
    let o = track(&scene.join("ir"), Some(&small), &out, &[]);
    assert_fails(&o, &out, &["96x64", "320x240", "registered"]);
    assert!(!out.join("masks").exists() && !out.join("tracks.txt").exists());
    // A config with an unknown key.
    let cfg = tmp.path().join("bad.toml");
    fs::write(&cfg, "[track]\nmax_coats = 3\n").unwrap();
    let o = track(
        &scene.join("ir"),
        None,
        &out,
        &["--config", cfg.to_str().unwrap()],
    );
    assert_fails(&o, &out, &["bad.toml", "max_coats"]);
    // A good config is used.
    fs::write(&cfg, "[track]\nmin_duration = 1000\n").unwrap();
    let o = track(
        &scene.join("ir"),
        None,
        &out,
        &["--config", cfg.to_str().unwrap()],
    );
    assert_ok(&o);
    assert!(stdout(&o).contains("0 objects"), "{}", stdout(&o));
    assert_eq!(fs::read_to_string(out.join("tracks.txt")).unwrap(), "");
}

#[test]
fn track_motion_source_comes_from_the_option_or_the_config() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 12);
    let out = tmp.path().join("out");
    // The visible frames alone need them.
    let o = track(&scene.join("ir"), None, &out, &["--motion", "rgb"]);
    assert_fails(&o, &out, &["--motion rgb", "--rgb"]);
    let o = track(&scene.join("ir"), None, &out, &["--motion", "both"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("ir, rgb, fused"), "{}", stderr(&o));
    assert!(!out.exists());
    // A [motion] table is read; its values are checked.
    let cfg = tmp.path().join("motion.toml");
    fs::write(&cfg, "[motion]\nrgb_scale = 9\n").unwrap();
    let o = track(
        &scene.join("ir"),
        Some(&scene.join("rgb")),
        &out,
        &["--config", cfg.to_str().unwrap()],
    );
    assert_fails(&o, &out, &["rgb_scale"]);
    // IR-only motion from the file equals IR-only motion from the option.
    fs::write(&cfg, "[motion]\nsource = \"ir\"\n").unwrap();
    let rgb = scene.join("rgb");
    assert_ok(&track(
        &scene.join("ir"),
        Some(&rgb),
        &out,
        &["--config", cfg.to_str().unwrap()],
    ));
    let from_file = fs::read(out.join("tracks.txt")).unwrap();
    let out2 = tmp.path().join("out2");
    assert_ok(&track(
        &scene.join("ir"),
        Some(&rgb),
        &out2,
        &["--motion", "ir"],
    ));
    assert_eq!(from_file, fs::read(out2.join("tracks.txt")).unwrap());
}

#[test]
fn track_object_scale_comes_from_the_frame_size_the_option_or_the_config() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 12);
    let (ir, rgb) = (scene.join("ir"), scene.join("rgb"));
    let out = tmp.path().join("out");
    let o = track(&ir, Some(&rgb), &out, &[]);
    assert_ok(&o);
    assert!(
        stdout(&o).contains("object scale 1.00 (auto: 320x240 against 320x240)"),
        "{}",
        stdout(&o)
    );
    let o = track(&ir, Some(&rgb), &out, &["--object-scale", "0.5"]);
    assert_ok(&o);
    assert!(
        stdout(&o).contains("object scale 0.50 (--object-scale)"),
        "{}",
        stdout(&o)
    );
    let cfg = tmp.path().join("scale.toml");
    fs::write(&cfg, "object_scale = 2\n").unwrap();
    let o = track(&ir, Some(&rgb), &out, &["--config", cfg.to_str().unwrap()]);
    assert_ok(&o);
    assert!(
        stdout(&o).contains("object scale 2.00 (the settings)"),
        "{}",
        stdout(&o)
    );
    let fresh = tmp.path().join("fresh");
    for bad in ["0", "-1", "huge"] {
        let o = track(&ir, Some(&rgb), &fresh, &[&format!("--object-scale={bad}")]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
        assert!(stderr(&o).contains("object_scale"), "{bad}: {}", stderr(&o));
        assert!(!fresh.exists());
    }
    // The other top-level key of a config file, as Tracker.config_toml writes it.
    fs::write(
        &cfg,
        "homography = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\n",
    )
    .unwrap();
    let identity = tmp.path().join("identity");
    assert_ok(&track(
        &ir,
        Some(&rgb),
        &identity,
        &["--config", cfg.to_str().unwrap()],
    ));
    let plain = track(&ir, Some(&rgb), &fresh, &[]);
    assert_ok(&plain);
    assert_eq!(
        fs::read(identity.join("tracks.txt")).unwrap(),
        fs::read(fresh.join("tracks.txt")).unwrap()
    );
    fs::remove_dir_all(&fresh).unwrap();
    fs::write(&cfg, "object_scale = 0\n").unwrap();
    let o = track(
        &ir,
        Some(&rgb),
        &fresh,
        &["--config", cfg.to_str().unwrap()],
    );
    assert_fails(&o, &fresh, &["object_scale"]);
}

/// The rows of a `tracks.txt`, sorted by frame and id.
fn sorted_rows(p: &Path) -> Vec<(u32, u32, f64, f64, f64, f64)> {
    let mut r = mot_rows(p);
    r.sort_by_key(|x| (x.0, x.1));
    r
}

/// The events of an `events.json` written one per line: the lines without their commas,
/// sorted.
fn event_lines(path: &Path) -> Vec<String> {
    let text = fs::read_to_string(path).unwrap();
    assert!(text.starts_with('[') && text.ends_with("]\n"), "{text}");
    let mut lines: Vec<String> = text
        .lines()
        .filter(|l| l.trim_start().starts_with('{'))
        .map(|l| l.trim_end_matches(',').to_string())
        .collect();
    // Commas between the events, none after the last.
    let n = text.matches("\"frame\"").count();
    assert_eq!(text.matches("},\n").count(), n.saturating_sub(1), "{text}");
    lines.sort();
    lines
}

#[test]
fn track_no_history_writes_the_same_tracks_and_events_streamed() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 90);
    let (kept, bounded) = (tmp.path().join("kept"), tmp.path().join("bounded"));
    let rgb = scene.join("rgb");
    let a = track(&scene.join("ir"), Some(&rgb), &kept, &[]);
    assert_ok(&a);
    let b = track(
        &scene.join("ir"),
        Some(&rgb),
        &bounded,
        &["--no-history", "--overlays"],
    );
    assert_ok(&b);
    assert!(stdout(&b).contains("3 objects"), "{}", stdout(&b));
    // The same summary counts.
    let counts = |o: &Output| {
        stdout(o)
            .lines()
            .last()
            .unwrap_or("")
            .split(';')
            .next()
            .map(str::to_string)
    };
    assert_eq!(counts(&a), counts(&b));
    let rows = sorted_rows(&kept.join("tracks.txt"));
    assert!(rows.len() > 150, "{}", rows.len());
    assert_eq!(rows, sorted_rows(&bounded.join("tracks.txt")));
    let events = event_lines(&kept.join("events.json"));
    assert!(events.len() >= 5, "{events:?}");
    assert_eq!(events, event_lines(&bounded.join("events.json")));
    assert_eq!(
        fs::read(kept.join("masks/000045.png")).unwrap(),
        fs::read(bounded.join("masks/000045.png")).unwrap()
    );
    // Nothing staged is left behind.
    assert_eq!(
        names(&bounded),
        ["events.json", "masks", "motion", "overlays", "tracks.txt"]
    );
}

#[test]
fn track_no_history_hands_out_tracks_before_the_end_and_fails_cleanly() {
    // Traffic (a car leaves at about frame 95 of 120) and a short revision window: the vehicles that
    // leave are written while the run goes on.
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    let o = fluxtrack(&[
        "synth",
        "traffic",
        "--out",
        scene.to_str().unwrap(),
        "--frames",
        "120",
    ]);
    assert_ok(&o);
    let cfg = tmp.path().join("short.toml");
    fs::write(&cfg, "[track]\nrevise_window = 5\nmax_coast = 3\n").unwrap();
    let out = tmp.path().join("out");
    let args = ["--no-history", "--config", cfg.to_str().unwrap()];
    let o = track(&scene.join("ir"), None, &out, &args);
    assert_ok(&o);
    let events = event_lines(&out.join("events.json"));
    assert!(!events.is_empty());
    // Written in the order trajectories became final: not all at the end (`finish` alone
    // would have written its rows sorted by frame).
    let rows = mot_rows(&out.join("tracks.txt"));
    assert!(rows.windows(2).any(|w| w[1].0 < w[0].0), "{rows:?}");
    let kept = tmp.path().join("kept");
    assert_ok(&track(&scene.join("ir"), None, &kept, &args[1..]));
    assert_eq!(
        sorted_rows(&out.join("tracks.txt")),
        sorted_rows(&kept.join("tracks.txt"))
    );
    assert_eq!(events, event_lines(&kept.join("events.json")));
    // A bad input frame mid-way: nothing is published, no staged file remains.
    let broken = tmp.path().join("broken");
    fs::create_dir(&broken).unwrap();
    for (k, name) in names(&scene.join("ir")).iter().enumerate() {
        let src = scene.join("ir").join(name);
        if k == 60 {
            // A valid header (the checks before the run pass), a truncated body.
            let png = fs::read(&src).unwrap();
            fs::write(broken.join(name), &png[..png.len().min(80)]).unwrap();
        } else {
            fs::copy(&src, broken.join(name)).unwrap();
        }
    }
    let bad = tmp.path().join("bad");
    let o = track(&broken, None, &bad, &args);
    assert!(!o.status.success());
    assert!(!bad.exists() || names(&bad).is_empty(), "{:?}", names(&bad));
}

#[test]
fn track_outputs_writes_only_what_is_asked_and_the_same_files() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 40);
    let (ir, rgb) = (scene.join("ir"), scene.join("rgb"));
    let all = tmp.path().join("all");
    let o = track(&ir, Some(&rgb), &all, &[]);
    assert_ok(&o);
    // The summary says where the time beside the pipeline went.
    for needle in ["time beside the pipeline: reading", "syncing", "publishing"] {
        assert!(
            stdout(&o).contains(needle),
            "{needle:?} not in {}",
            stdout(&o)
        );
    }
    assert_eq!(
        names(&all),
        ["events.json", "masks", "motion", "tracks.txt"]
    );
    let only_tracks = tmp.path().join("tracks");
    assert_ok(&track(
        &ir,
        Some(&rgb),
        &only_tracks,
        &["--outputs", "tracks"],
    ));
    assert_eq!(names(&only_tracks), ["tracks.txt"]);
    assert_eq!(
        fs::read(all.join("tracks.txt")).unwrap(),
        fs::read(only_tracks.join("tracks.txt")).unwrap()
    );
    let images = tmp.path().join("images");
    assert_ok(&track(
        &ir,
        Some(&rgb),
        &images,
        &["--outputs", "masks,overlays", "--no-history"],
    ));
    assert_eq!(names(&images), ["masks", "overlays"]);
    for f in ["000001.png", "000020.png", "000040.png"] {
        assert_eq!(
            fs::read(all.join("masks").join(f)).unwrap(),
            fs::read(images.join("masks").join(f)).unwrap(),
            "{f}"
        );
    }
    // An unknown kind is refused by name, before anything is written.
    let bad = tmp.path().join("bad");
    let o = track(&ir, Some(&rgb), &bad, &["--outputs", "tracks,mask"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    for needle in ["'mask'", "--outputs", "possible values", "masks"] {
        assert!(
            stderr(&o).contains(needle),
            "{needle:?} not in {}",
            stderr(&o)
        );
    }
    assert!(!bad.exists());
}

#[test]
fn track_stops_on_a_frame_that_fails_to_decode_mid_run_publishing_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("scene");
    synth_scene(&scene, 30);
    // Valid headers with the pixel data cut off: they pass the checks before the run and
    // fail only when the reading threads decode them, one in each input.
    for path in [scene.join("ir/000020.png"), scene.join("rgb/000025.png")] {
        let bytes = fs::read(&path).unwrap();
        fs::write(&path, &bytes[..bytes.len() - 40]).unwrap();
    }
    let out = tmp.path().join("out");
    let o = track(
        &scene.join("ir"),
        Some(&scene.join("rgb")),
        &out,
        &["--overlays"],
    );
    assert_fails(&o, &out, &["000020.png"]);
    assert!(!out.exists(), "{:?}", fs::read_dir(&out).map(|d| d.count()));
    // The colour frame alone.
    let ir = tmp.path().join("ir");
    fs::create_dir(&ir).unwrap();
    for i in 1..=30 {
        let name = format!("{i:06}.png");
        let src = if i == 20 {
            scene.join("ir/000019.png")
        } else {
            scene.join("ir").join(&name)
        };
        fs::copy(src, ir.join(&name)).unwrap();
    }
    let o = track(&ir, Some(&scene.join("rgb")), &out, &[]);
    assert_fails(&o, &out, &["000025.png"]);
    assert!(!out.exists());
}
