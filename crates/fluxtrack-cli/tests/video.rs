//! Video files in (`motion --input`, `track --ir/--rgb`) and out (`track --overlay-video`),
//! with the real `ffmpeg` and `ffprobe`: every test writes its videos with ffmpeg from a
//! generated scene, and skips, saying so, where ffmpeg is not installed.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::*;

/// Whether ffmpeg and ffprobe run; tests print why they are skipped otherwise.
fn have_ffmpeg() -> bool {
    let runs = |p: &str| {
        Command::new(p)
            .arg("-version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    let ok = runs("ffmpeg") && runs("ffprobe");
    if !ok {
        eprintln!("skipped: ffmpeg and ffprobe are not on PATH (apt-get install ffmpeg)");
    }
    ok
}

fn ffmpeg(args: &[&str]) {
    let o = Command::new("ffmpeg")
        .args(["-hide_banner", "-v", "error", "-y"])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "ffmpeg {args:?}: {}", stderr(&o));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A generated crossing scene of `frames` frames at 320x240 (PNG folders ir/ and rgb/).
fn scene(dir: &Path, frames: u32) {
    assert_ok(&fluxtrack(&[
        "synth",
        "crossing",
        "--out",
        s(dir),
        "--frames",
        &frames.to_string(),
        "--size",
        "320x240",
    ]));
}

/// Encodes a folder of NNNNNN.png frames as H.264 (crf 18, yuv420p) at `fps`.
fn encode(frames: &Path, video: &Path, fps: &str) {
    let pattern = frames.join("%06d.png");
    ffmpeg(&[
        "-framerate",
        fps,
        "-i",
        s(&pattern),
        "-c:v",
        "libx264",
        "-crf",
        "18",
        "-pix_fmt",
        "yuv420p",
        s(video),
    ]);
}

fn track(ir: &Path, rgb: Option<&Path>, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["track", "--ir", s(ir), "--out", s(out)];
    if let Some(r) = rgb {
        args.extend(["--rgb", s(r)]);
    }
    args.extend_from_slice(extra);
    fluxtrack(&args)
}

/// `fluxtrack` with PATH replaced by `path` (no ffmpeg there).
fn fluxtrack_with_path(args: &[&str], path: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fluxtrack"))
        .args(args)
        .env("PATH", path)
        .output()
        .unwrap()
}

/// The stream facts ffprobe gives of a video: width, height, frames, rate.
fn probe(video: &Path) -> (u32, u32, u32, String) {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=width,height,nb_read_frames,avg_frame_rate",
        ])
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(video)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let get = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{k}=")))
            .unwrap()
            .to_string()
    };
    (
        get("width").parse().unwrap(),
        get("height").parse().unwrap(),
        get("nb_read_frames").parse().unwrap(),
        get("avg_frame_rate"),
    )
}

type Row = (u32, u32, f64, f64, f64, f64);

fn iou(a: &Row, b: &Row) -> f64 {
    let ix = (a.2 + a.4).min(b.2 + b.4) - a.2.max(b.2);
    let iy = (a.3 + a.5).min(b.3 + b.5) - a.3.max(b.3);
    let inter = ix.max(0.0) * iy.max(0.0);
    inter / (a.4 * a.5 + b.4 * b.5 - inter)
}

/// The fraction of the rows of `a` that `b` matches (same frame, IoU >= 0.5), each track of
/// `a` followed by one track of `b`.
fn agreement(a: &[Row], b: &[Row]) -> f64 {
    let mut matched = 0;
    let mut pairs = std::collections::HashMap::new();
    for r in a {
        let best = b
            .iter()
            .filter(|p| p.0 == r.0)
            .max_by(|x, y| iou(r, x).total_cmp(&iou(r, y)))
            .filter(|p| iou(r, p) >= 0.5);
        if let Some(p) = best {
            matched += 1;
            let id = *pairs.entry(r.1).or_insert(p.1);
            assert_eq!(
                id, p.1,
                "track {} of the first run is split in the second",
                r.1
            );
        }
    }
    matched as f64 / a.len().max(1) as f64
}

/// The error line of a failed run (exit code 1, nothing published in `out`).
fn error_line(o: &Output, out: &Path) -> String {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !out.join("masks").exists() && !out.join("motion").exists(),
        "something was published"
    );
    err.lines().last().unwrap_or_default().to_string()
}

#[test]
fn h264_videos_track_like_the_png_folders_and_write_an_overlay_video() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("scene");
    scene(&sc, 60);
    let (ir, rgb) = (tmp.path().join("ir.mp4"), tmp.path().join("rgb.mkv"));
    encode(&sc.join("ir"), &ir, "30");
    encode(&sc.join("rgb"), &rgb, "30");

    let png = tmp.path().join("png");
    assert_ok(&track(&sc.join("ir"), Some(&sc.join("rgb")), &png, &[]));
    let vid = tmp.path().join("vid");
    let overlay = tmp.path().join("overlay.mp4");
    let o = track(
        &ir,
        Some(&rgb),
        &vid,
        &["--overlay-video", s(&overlay), "--overlays"],
    );
    assert_ok(&o);
    assert!(
        stdout(&o).contains("frame rate 30 fps (the video's rate)"),
        "{}",
        stdout(&o)
    );
    // Numbered outputs, 1-based like tracks.txt.
    let frames: Vec<String> = (1..=60).map(|i| format!("{i:06}.png")).collect();
    for sub in ["masks", "motion", "overlays"] {
        assert_eq!(names(&vid.join(sub)), frames, "{sub}");
    }
    // events.json counts frames from 1, as tracks.txt: frame N is image N of either run.
    for run in [&png, &vid] {
        let events = fs::read_to_string(run.join("events.json")).unwrap();
        assert!(
            events.contains("{\"frame\": 1, \"image\": \"000001\", \"kind\": \"appearance\""),
            "{events}"
        );
        for line in events.lines().filter(|l| l.contains("\"frame\"")) {
            let num = |key: &str| {
                let rest = &line[line.find(key).unwrap() + key.len()..];
                rest.trim_start_matches([' ', '"'])
                    .split(|c: char| !c.is_ascii_digit())
                    .next()
                    .unwrap()
                    .parse::<u32>()
                    .unwrap()
            };
            assert_eq!(num("\"frame\":"), num("\"image\":"), "{line}");
        }
    }
    let (a, b) = (
        mot_rows(&png.join("tracks.txt")),
        mot_rows(&vid.join("tracks.txt")),
    );
    assert!(a.len() > 100, "{}", a.len());
    let (ab, ba) = (agreement(&a, &b), agreement(&b, &a));
    assert!(ab >= 0.98 && ba >= 0.98, "{ab} {ba}");
    // The overlay video: every frame, the input's size and rate, and the pictures of the
    // overlays (H.264 is lossy: compared on average).
    assert_eq!(probe(&overlay), (320, 240, 60, "30/1".to_string()));
    let decoded = tmp.path().join("decoded");
    fs::create_dir(&decoded).unwrap();
    ffmpeg(&[
        "-i",
        s(&overlay),
        "-frames:v",
        "1",
        s(&decoded.join("%06d.png")),
    ]);
    let first = image::open(decoded.join("000001.png")).unwrap().into_rgb8();
    let drawn = image::open(vid.join("overlays/000001.png"))
        .unwrap()
        .into_rgb8();
    let diff: f64 = first
        .as_raw()
        .iter()
        .zip(drawn.as_raw())
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs())
        .sum::<f64>()
        / first.as_raw().len() as f64;
    assert!(diff < 3.0, "mean difference {diff}");
    // Nothing staged is left beside the video.
    let left: Vec<String> = names(tmp.path())
        .into_iter()
        .filter(|n| n.contains("partial"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn fps_sets_the_overlay_rate_and_scales_the_tracker() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("scene");
    scene(&sc, 30);
    let out = tmp.path().join("out");
    // Into OUT, which the run creates.
    let overlay = out.join("o.mkv");
    let o = track(
        &sc.join("ir"),
        None,
        &out,
        &["--fps", "15", "--overlay-video", s(&overlay)],
    );
    assert_ok(&o);
    assert!(
        stdout(&o).contains("frame rate 15 fps (--fps)"),
        "{}",
        stdout(&o)
    );
    assert_eq!(probe(&overlay), (320, 240, 30, "15/1".to_string()));
    assert_eq!(
        names(&out),
        ["events.json", "masks", "motion", "o.mkv", "tracks.txt"]
    );
    // A video's rate is its own: 25 fps here.
    let ir = tmp.path().join("ir.mp4");
    encode(&sc.join("ir"), &ir, "25");
    let out25 = tmp.path().join("out25");
    let o = track(&ir, None, &out25, &[]);
    assert_ok(&o);
    assert!(
        stdout(&o).contains("frame rate 25 fps (the video's rate)"),
        "{}",
        stdout(&o)
    );
    let bad = track(&ir, None, &tmp.path().join("x"), &["--fps", "0"]);
    assert_eq!(
        error_line(&bad, &tmp.path().join("x")),
        "error: --fps must be a number of frames per second in (0, 1000], got 0"
    );
}

/// A 16-bit grey square moving over a flat 16-bit background, whose contrast is lost at 8
/// bits (1024 and 1224 both read as 4 there), piped into ffmpeg as FFV1 gray16le.
fn write_gray16_video(path: &Path, frames: u32) {
    let (w, h) = (96usize, 64usize);
    let mut child = Command::new("ffmpeg")
        .args(["-hide_banner", "-v", "error", "-y", "-f", "rawvideo"])
        .args(["-pix_fmt", "gray16le", "-s", "96x64", "-framerate", "30"])
        .args(["-i", "-", "-c:v", "ffv1", "-pix_fmt", "gray16le"])
        .arg(path)
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    for i in 0..frames as usize {
        let x0 = 4 + 5 * i;
        let mut bytes = Vec::with_capacity(2 * w * h);
        for y in 0..h {
            for x in 0..w {
                let inside = (x0..x0 + 12).contains(&x) && (26..38).contains(&y);
                let v: u16 = if inside { 1224 } else { 1024 };
                bytes.extend_from_slice(&v.to_le_bytes());
            }
        }
        stdin.write_all(&bytes).unwrap();
    }
    drop(stdin);
    assert!(child.wait().unwrap().success());
}

#[test]
fn ffv1_gray16_video_is_read_as_16_bit() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let video = tmp.path().join("ir16.mkv");
    write_gray16_video(&video, 14);
    let out = tmp.path().join("out");
    let o = motion(&video, &out, &["--threshold", "4"]);
    assert_ok(&o);
    assert!(stdout(&o).contains("14 frames"), "{}", stdout(&o));
    let frames: Vec<String> = (1..=14).map(|i| format!("{i:06}.png")).collect();
    assert_eq!(names(&out.join("motion")), frames);
    // The square moves right at 5 px per frame: found only with the 16-bit values.
    let (a, b) = (
        centroid_x(&read_mask(&out.join("motion/000005.png"))),
        centroid_x(&read_mask(&out.join("motion/000009.png"))),
    );
    assert!((b - a - 20.0).abs() < 3.0, "{a} {b}");
}

#[test]
fn a_truncated_video_is_processed_up_to_its_end_with_a_warning() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    // Noisy frames: each one's packet is large, so the cut leaves several whole ones.
    let sc = tmp.path().join("scene");
    scene(&sc, 16);
    let whole = tmp.path().join("whole.mkv");
    encode(&sc.join("ir"), &whole, "30");
    let bytes = fs::read(&whole).unwrap();
    let cut = tmp.path().join("cut.mkv");
    fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let out = tmp.path().join("out");
    let o = motion(&cut, &out, &[]);
    assert_ok(&o);
    let written = names(&out.join("motion")).len();
    assert!((3..16).contains(&written), "{written}");
    let err = stderr(&o);
    let warning = format!(
        "warning: {} is truncated or damaged: the {written} frames that could be read were \
         processed (ffmpeg: ",
        cut.display()
    );
    assert!(err.starts_with(&warning), "{err}");
    // The same through `track`.
    let tout = tmp.path().join("tout");
    let o = track(&cut, None, &tout, &[]);
    assert_ok(&o);
    assert!(stderr(&o).starts_with(&warning), "{}", stderr(&o));
    assert_eq!(names(&tout.join("masks")).len(), written);
}

#[test]
fn bad_video_inputs_give_clear_errors() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // Not a video at all.
    let junk = tmp.path().join("junk.mp4");
    fs::write(&junk, "not a video\n").unwrap();
    assert_eq!(
        error_line(&motion(&junk, &out, &[]), &out),
        format!(
            "error: cannot read the video {}: Invalid data found when processing input",
            junk.display()
        )
    );
    // Sound only.
    let sound = tmp.path().join("sound.mka");
    ffmpeg(&["-f", "lavfi", "-i", "sine=duration=0.5", s(&sound)]);
    assert_eq!(
        error_line(&motion(&sound, &out, &[]), &out),
        format!("error: {} holds no video stream", sound.display())
    );
    // IR and RGB videos of different lengths.
    let frames = tmp.path().join("frames");
    write_frames(&frames, 12, |i| format!("{:06}.png", i + 1));
    let (ir, rgb) = (tmp.path().join("ir.mp4"), tmp.path().join("rgb.mp4"));
    encode(&frames, &ir, "30");
    fs::remove_file(frames.join("000012.png")).unwrap();
    encode(&frames, &rgb, "30");
    assert_eq!(
        error_line(&track(&ir, Some(&rgb), &out, &[]), &out),
        format!(
            "error: {} holds 12 frames but {} holds 11; IR and RGB frames are paired in \
             order, so the counts must agree",
            ir.display(),
            rgb.display()
        )
    );
    // A video and a folder (of 11 frames now) of another size.
    let sc = tmp.path().join("scene");
    scene(&sc, 11);
    let big = tmp.path().join("big.mp4");
    encode(&sc.join("ir"), &big, "30");
    assert_eq!(
        error_line(&track(&big, Some(&frames), &out, &[]), &out),
        format!(
            "error: the RGB frames ({}, ...) are 96x64 but the IR frames ({}, ...) are \
             320x240; the two must be registered to the same size, or give --homography \
             H.txt (from `fluxtrack register`) to warp the colour frames onto the IR grid",
            frames.join("000001.png").display(),
            big.display()
        )
    );
    // An overlay video of unknown container, or that cannot be written: nothing published.
    let bad = tmp.path().join("tracks.gif");
    assert_eq!(
        error_line(&track(&ir, None, &out, &["--overlay-video", s(&bad)]), &out),
        format!(
            "error: cannot tell the container of {} from its name: use a name ending in \
             .mp4, .mkv, .mov or .avi",
            bad.display()
        )
    );
    let nowhere = tmp.path().join("no/such/folder/tracks.mp4");
    let line = error_line(
        &track(&ir, None, &out, &["--overlay-video", s(&nowhere)]),
        &out,
    );
    assert!(
        line.starts_with(&format!(
            "error: ffmpeg failed writing {} (exit status: 1): ",
            nowhere.display()
        )),
        "{line}"
    );
    assert!(!out.exists() || names(&out).is_empty(), "{:?}", names(&out));
}

/// A folder holding links to the named programs only.
fn path_with(dir: &Path, programs: &[&str]) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    for p in programs {
        let which = Command::new("sh")
            .args(["-c", &format!("command -v {p}")])
            .output()
            .unwrap();
        let target = stdout(&which).trim().to_string();
        std::os::unix::fs::symlink(target, dir.join(p)).unwrap();
    }
    dir.to_path_buf()
}

#[test]
fn missing_ffmpeg_is_a_clear_error() {
    if !have_ffmpeg() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("frames");
    write_frames(&frames, 8, |i| format!("{:06}.png", i + 1));
    let video = tmp.path().join("v.mp4");
    encode(&frames, &video, "30");
    let out = tmp.path().join("out");
    let empty = path_with(&tmp.path().join("empty"), &[]);
    let args = ["motion", "--input", s(&video), "--out", s(&out)];
    let o = fluxtrack_with_path(&args, &empty);
    let hint = "not found: reading and writing video files needs FFmpeg; install it (e.g. \
                `apt-get install ffmpeg`) so that ffmpeg and ffprobe are on PATH, or give \
                folders of images";
    assert_eq!(error_line(&o, &out), format!("error: ffprobe {hint}"));
    // ffprobe alone: the decoder is missing.
    let probe_only = path_with(&tmp.path().join("probe_only"), &["ffprobe"]);
    let o = fluxtrack_with_path(&args, &probe_only);
    assert_eq!(error_line(&o, &out), format!("error: ffmpeg {hint}"));
    // Folders need no ffmpeg, but an overlay video does.
    let o = fluxtrack_with_path(
        &[
            "track",
            "--ir",
            s(&frames),
            "--out",
            s(&out),
            "--overlay-video",
            s(&tmp.path().join("o.mp4")),
        ],
        &empty,
    );
    assert_eq!(error_line(&o, &out), format!("error: ffmpeg {hint}"));
    let o = fluxtrack_with_path(&["motion", "--input", s(&frames), "--out", s(&out)], &empty);
    assert_ok(&o);
}
