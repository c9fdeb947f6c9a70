//! End-to-end tests of `fluxtrack register`, `track --homography`, `track --roi` and
//! `motion --roi`, and of their bad inputs.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::fs;
use std::path::Path;

use common::*;
use fluxcore::register::{warp_rgb_into, Homography};
use fluxcore::{ColorView, OwnedColor};
use image::{GrayImage, Luma, RgbImage};

/// RGB (twice the IR size) to IR: scale 0.5, a 2 degree rotation, a shift.
fn camera() -> Homography {
    let (c, s) = (2f64.to_radians().cos(), 2f64.to_radians().sin());
    Homography::new([
        [0.5 * c, -0.5 * s, 3.0],
        [0.5 * s, 0.5 * c, -1.5],
        [0.0, 0.0, 1.0],
    ])
    .unwrap()
}

fn write(path: &Path, text: &str) {
    fs::write(path, text).unwrap();
}

fn pairs_csv(h: &Homography, noise: f64) -> String {
    let mut text = String::from("rgb_x,rgb_y,ir_x,ir_y\n");
    for k in 0..8 {
        let t = f64::from(k);
        let (x, y) = (
            30.0 + 580.0 * (0.37 * t).fract(),
            20.0 + 440.0 * (0.61 * t + 0.2).fract(),
        );
        let (u, v) = h.map(x, y).unwrap();
        // Deterministic noise of up to `noise` px in each coordinate.
        let (e, f) = (noise * (2.3 * t).sin(), noise * (1.7 * t + 0.4).cos());
        text.push_str(&format!("{x},{y},{},{}\n", u + e, v + f));
    }
    text
}

/// `fluxtrack register --points CSV --out OUT`.
fn register(csv: &Path, out: &Path) -> std::process::Output {
    fluxtrack(&[
        "register",
        "--points",
        csv.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
}

#[test]
fn register_writes_the_homography_and_prints_its_error() {
    let tmp = tempfile::tempdir().unwrap();
    let (csv, out) = (tmp.path().join("pairs.csv"), tmp.path().join("H.txt"));
    let h = camera();
    write(&csv, &pairs_csv(&h, 0.3));
    let o = register(&csv, &out);
    assert_ok(&o);
    let said = stdout(&o);
    assert!(
        said.contains("8 point pairs; reprojection error RMS"),
        "{said}"
    );
    let rms: f64 = said
        .split("RMS ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(rms > 0.05 && rms < 0.5, "{said}");
    let got: Homography = fs::read_to_string(&out).unwrap().parse().unwrap();
    // Within half a pixel of the true mapping at the points and the centre (beyond the
    // points' hull 8 pairs with 0.3 px of noise leave it less certain).
    let mut at: Vec<(f64, f64)> = pairs_csv(&h, 0.0)
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0], v[1])
        })
        .collect();
    at.push((320.0, 240.0));
    for (x, y) in at {
        let (a, b) = (got.map(x, y).unwrap(), h.map(x, y).unwrap());
        assert!(
            (a.0 - b.0).hypot(a.1 - b.1) < 0.5,
            "({x}, {y}): {a:?} vs {b:?}"
        );
    }
    assert_eq!(
        names(tmp.path()),
        ["H.txt", "pairs.csv"],
        "nothing else is left"
    );
}

#[test]
fn register_rejects_degenerate_and_malformed_pairs() {
    let tmp = tempfile::tempdir().unwrap();
    let (csv, out) = (tmp.path().join("pairs.csv"), tmp.path().join("H.txt"));
    for (text, needle) in [
        (
            "0,0,1,1\n10,0,6,1\n10,10,6,6\n",
            "at least 4 point pairs, got 3",
        ),
        (
            "0,0,1,1\n10,0,6,1\n10,10,6,6\n10,0,2,9\n",
            "pairs 2 and 4 have the same RGB point",
        ),
        (
            "0,0,1,1\n10,0,6,1\n20,0,9,2\n30,0,14,1\n40,0,20,3\n",
            "all 5 RGB points lie on one line",
        ),
        (
            "0,0,1,1\n10,0,6,1\n20,0,9,2\n0,10,1,6\n",
            "pairs 1, 2 and 3 lie on one line",
        ),
        ("0,0,1,1\n10,0,6\n", "line 2 holds 3 values"),
        ("0,0,1,1\n10,zero,6,1\n", "line 2"),
    ] {
        write(&csv, text);
        let o = register(&csv, &out);
        assert_eq!(o.status.code(), Some(1), "{text}");
        let err = stderr(&o);
        assert!(
            err.contains(needle) && err.contains("pairs.csv"),
            "{text}: {err}"
        );
        assert!(!out.exists());
    }
    let o = fluxtrack(&[
        "register",
        "--points",
        "/nonexistent/pairs.csv",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        stderr(&o).contains("cannot read /nonexistent/pairs.csv"),
        "{}",
        stderr(&o)
    );
}

/// A generated scene (IR 160x120) with its colour frames at 320x240 through `camera()`.
fn scene_with_big_rgb(dir: &Path) {
    let o = fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        dir.to_str().unwrap(),
        "--frames",
        "50",
        "--size",
        "160x120",
        "--seed",
        "3",
    ]);
    assert_ok(&o);
    let big = dir.join("rgb_big");
    fs::create_dir_all(&big).unwrap();
    let inv = camera().inverse();
    for name in names(&dir.join("rgb")) {
        let small = image::open(dir.join("rgb").join(&name))
            .unwrap()
            .into_rgb8();
        let a = ndarray::Array3::from_shape_vec((120, 160, 3), small.into_raw()).unwrap();
        let mut out = None;
        warp_rgb_into(&inv, ColorView::U8(a.view()), (240, 320), &mut out).unwrap();
        let Some(OwnedColor::U8(w)) = out else {
            panic!("type")
        };
        RgbImage::from_raw(320, 240, w.into_raw_vec_and_offset().0)
            .unwrap()
            .save(big.join(&name))
            .unwrap();
    }
}

fn track(dir: &Path, rgb: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let (ir, rgb) = (dir.join("ir"), dir.join(rgb));
    let mut args = vec![
        "track",
        "--ir",
        ir.to_str().unwrap(),
        "--rgb",
        rgb.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    fluxtrack(&args)
}

#[test]
fn track_warps_colour_frames_of_another_size_by_the_homography() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    scene_with_big_rgb(&seq);
    let hfile = tmp.path().join("H.txt");
    write(&hfile, &camera().to_text());
    // Without the homography: the sizes differ, and the error says what to do.
    let o = track(&seq, "rgb_big", &tmp.path().join("plain"), &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("320x240") && stderr(&o).contains("--homography"),
        "{}",
        stderr(&o)
    );
    let reg = tmp.path().join("reg");
    assert_ok(&track(&seq, "rgb", &reg, &[]));
    let warped = tmp.path().join("warped");
    assert_ok(&track(
        &seq,
        "rgb_big",
        &warped,
        &["--homography", hfile.to_str().unwrap(), "--overlays"],
    ));
    let overlay = image::open(
        warped
            .join("overlays")
            .join(&names(&warped.join("overlays"))[0]),
    )
    .unwrap();
    assert_eq!((overlay.width(), overlay.height()), (160, 120));
    let (a, b) = (
        mot_rows(&reg.join("tracks.txt")),
        mot_rows(&warped.join("tracks.txt")),
    );
    assert!(!a.is_empty());
    let ids = |rows: &[(u32, u32, f64, f64, f64, f64)]| {
        let mut v: Vec<u32> = rows.iter().map(|r| r.1).collect();
        v.dedup();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    assert_eq!(ids(&a), ids(&b));
    // Per frame, boxes within a couple of pixels.
    let close = a
        .iter()
        .filter(|r| {
            b.iter().any(|s| {
                s.0 == r.0
                    && (s.2 - r.2).abs() <= 2.0
                    && (s.3 - r.3).abs() <= 2.0
                    && (s.4 - r.4).abs() <= 3.0
                    && (s.5 - r.5).abs() <= 3.0
            })
        })
        .count();
    assert!(
        close as f64 >= 0.9 * a.len() as f64,
        "{close} of {}",
        a.len()
    );
}

#[test]
fn bad_homography_files_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    fs::create_dir_all(&seq).unwrap();
    write_frames(&seq.join("ir"), 12, |i| format!("{i:03}.png"));
    write_frames(&seq.join("rgb"), 12, |i| format!("{i:03}.png"));
    let hfile = tmp.path().join("H.txt");
    for (text, needle) in [
        ("1 0 0\n0 1\n0 0 1\n", "line 2 holds 2 numbers"),
        ("1 0 0\n0 1 0\n", "found 2 rows"),
        ("1 2 3\n2 4 6\n0 0 1\n", "singular"),
        ("1 0 0\n0 1 nan\n0 0 1\n", "entry (2, 3) is NaN"),
    ] {
        write(&hfile, text);
        let out = tmp.path().join("out");
        let o = track(
            &seq,
            "rgb",
            &out,
            &["--homography", hfile.to_str().unwrap()],
        );
        assert_fails(&o, &out, &[needle, "H.txt"]);
    }
}

#[test]
fn track_and_motion_watch_only_the_roi() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    let o = fluxtrack(&[
        "synth",
        "traffic",
        "--out",
        seq.to_str().unwrap(),
        "--frames",
        "60",
        "--size",
        "160x120",
        "--seed",
        "2",
    ]);
    assert_ok(&o);
    let roi = tmp.path().join("roi.png");
    GrayImage::from_fn(160, 120, |x, _| Luma([if x < 80 { 255 } else { 0 }]))
        .save(&roi)
        .unwrap();
    let out = tmp.path().join("out");
    assert_ok(&track(&seq, "rgb", &out, &["--roi", roi.to_str().unwrap()]));
    let rows = mot_rows(&out.join("tracks.txt"));
    for r in &rows {
        assert!(r.2 + r.4 <= 80.0, "box outside the region: {r:?}");
    }
    let free = tmp.path().join("free");
    assert_ok(&track(&seq, "rgb", &free, &[]));
    let all = mot_rows(&free.join("tracks.txt"));
    assert!(
        all.iter().any(|r| r.2 >= 80.0),
        "the scene must have objects outside"
    );
    for name in names(&out.join("masks")) {
        let m = read_mask(&out.join("masks").join(&name));
        assert!(
            m.enumerate_pixels().all(|(x, _, p)| x < 80 || p[0] == 0),
            "{name}"
        );
    }
    let mo = tmp.path().join("mo");
    assert_ok(&motion(
        &seq.join("ir"),
        &mo,
        &["--roi", roi.to_str().unwrap()],
    ));
    let masks = names(&mo.join("motion"));
    assert_eq!(masks.len(), 60);
    let mut inside = 0;
    for name in masks {
        let m = read_mask(&mo.join("motion").join(&name));
        assert!(
            m.enumerate_pixels().all(|(x, _, p)| x < 80 || p[0] == 0),
            "{name}"
        );
        inside += m.pixels().filter(|p| p[0] > 0).count();
    }
    assert!(inside > 0);
}

#[test]
fn bad_roi_masks_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let seq = tmp.path().join("seq");
    write_frames(&seq.join("ir"), 12, |i| format!("{i:03}.png"));
    let roi = tmp.path().join("roi.png");
    GrayImage::from_pixel(50, 40, Luma([255]))
        .save(&roi)
        .unwrap();
    let out = tmp.path().join("out");
    let args = |o: &Path| {
        vec![
            "track".to_string(),
            "--ir".into(),
            seq.join("ir").to_str().unwrap().into(),
            "--out".into(),
            o.to_str().unwrap().into(),
            "--roi".into(),
            roi.to_str().unwrap().into(),
        ]
    };
    let run = |o: &Path| {
        let a = args(o);
        fluxtrack(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    assert_fails(&run(&out), &out, &["roi.png is 50x40", "are 96x64"]);
    GrayImage::from_pixel(W, H, Luma([0])).save(&roi).unwrap();
    assert_fails(&run(&out), &out, &["watches no pixel"]);
    let o = motion(&seq.join("ir"), &out, &["--roi", "/nonexistent/roi.png"]);
    assert_eq!(o.status.code(), Some(1));
}
