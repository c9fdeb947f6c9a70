//! Helpers shared by the end-to-end tests of the `fluxtrack` binary.
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)] // not every test file uses every helper

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use image::{GrayImage, Luma};

pub const W: u32 = 96;
pub const H: u32 = 64;
pub const SQUARE: u32 = 10;
pub const BACKGROUND: u8 = 40;
pub const FOREGROUND: u8 = 200;

/// Left edge of the moving square in frame `i` (5 px/frame).
pub fn square_x(i: u32) -> u32 {
    2 + 5 * i
}

pub const SQUARE_Y: u32 = 27;

pub fn square_frame(i: u32) -> GrayImage {
    let x0 = square_x(i);
    GrayImage::from_fn(W, H, |x, y| {
        let inside = (x0..x0 + SQUARE).contains(&x) && (SQUARE_Y..SQUARE_Y + SQUARE).contains(&y);
        Luma([if inside { FOREGROUND } else { BACKGROUND }])
    })
}

/// Writes frames `0..n` of the moving square, named by `name(i)`.
pub fn write_frames(dir: &Path, n: u32, name: impl Fn(u32) -> String) -> Vec<String> {
    fs::create_dir_all(dir).unwrap();
    (0..n)
        .map(|i| {
            let file = name(i);
            square_frame(i).save(dir.join(&file)).unwrap();
            file
        })
        .collect()
}

pub fn fluxtrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fluxtrack"))
        .args(args)
        .output()
        .expect("run fluxtrack")
}

pub fn motion(input: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "motion",
        "--input",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    fluxtrack(&args)
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

pub fn assert_ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        stdout(o),
        stderr(o)
    );
}

/// Asserts a clean failure: exit code 1, `error: ` message containing every `needle`, no
/// panic, and no OUT/motion nor staging folder left behind.
pub fn assert_fails(o: &Output, out: &Path, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(err.starts_with("error: "), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{needle:?} not in: {err}");
    }
    assert!(!out.join("motion").exists(), "OUT/motion was written");
    if out.exists() {
        let left: Vec<PathBuf> = fs::read_dir(out)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.to_string_lossy().contains("partial"))
            .collect();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}

pub fn read_mask(path: &Path) -> GrayImage {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::L8, "{}", path.display());
    img.into_luma8()
}

/// Sorted file names of a folder.
pub fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Mean column of the mask's set pixels.
pub fn centroid_x(mask: &GrayImage) -> f64 {
    let (mut sum, mut n) = (0.0, 0.0);
    for (x, _, p) in mask.enumerate_pixels() {
        if p[0] == 255 {
            sum += f64::from(x);
            n += 1.0;
        }
    }
    assert!(n > 0.0, "empty mask");
    sum / n
}

/// Parses MOTChallenge rows: (frame, id, x, y, w, h).
pub fn mot_rows(path: &Path) -> Vec<(u32, u32, f64, f64, f64, f64)> {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (v[0] as u32, v[1] as u32, v[2], v[3], v[4], v[5])
        })
        .collect()
}
