//! End-to-end tests of the `fluxtrack` binary.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};

const W: u32 = 96;
const H: u32 = 64;
const SQUARE: u32 = 10;
const BACKGROUND: u8 = 40;
const FOREGROUND: u8 = 200;

/// Left edge of the moving square in frame `i` (5 px/frame).
fn square_x(i: u32) -> u32 {
    2 + 5 * i
}

const SQUARE_Y: u32 = 27;

fn square_frame(i: u32) -> GrayImage {
    let x0 = square_x(i);
    GrayImage::from_fn(W, H, |x, y| {
        let inside = (x0..x0 + SQUARE).contains(&x) && (SQUARE_Y..SQUARE_Y + SQUARE).contains(&y);
        Luma([if inside { FOREGROUND } else { BACKGROUND }])
    })
}

/// Writes frames `0..n` of the moving square, named by `name(i)`.
fn write_frames(dir: &Path, n: u32, name: impl Fn(u32) -> String) -> Vec<String> {
    fs::create_dir_all(dir).unwrap();
    (0..n)
        .map(|i| {
            let file = name(i);
            square_frame(i).save(dir.join(&file)).unwrap();
            file
        })
        .collect()
}

fn fluxtrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fluxtrack"))
        .args(args)
        .output()
        .expect("run fluxtrack")
}

fn motion(input: &Path, out: &Path, extra: &[&str]) -> Output {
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

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn assert_ok(o: &Output) {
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
fn assert_fails(o: &Output, out: &Path, needles: &[&str]) {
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

fn read_mask(path: &Path) -> GrayImage {
    let img = image::open(path).unwrap();
    assert_eq!(img.color(), image::ColorType::L8, "{}", path.display());
    img.into_luma8()
}

/// Sorted file names of a folder.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Mean column of the mask's set pixels.
fn centroid_x(mask: &GrayImage) -> f64 {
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

#[test]
fn happy_path_one_mask_per_frame_with_the_square_where_it_is() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    let files = write_frames(&input, 12, |i| format!("frame_{i:03}.png"));
    let o = motion(&input, &out, &["--threads", "2"]);
    assert_ok(&o);
    let summary = stdout(&o);
    assert!(summary.contains("12 frames"), "{summary}");
    assert!(summary.contains("fps"), "{summary}");
    assert!(summary.contains(&out.join("motion").display().to_string()));
    assert_eq!(names(&out.join("motion")), files);
    assert_eq!(names(&out), ["motion"], "no staging folder left");
    for i in [0u32, 6, 11] {
        let mask = read_mask(&out.join("motion").join(format!("frame_{i:03}.png")));
        assert_eq!(mask.dimensions(), (W, H));
        assert!(mask.pixels().all(|p| p[0] == 0 || p[0] == 255));
        let cx = f64::from(square_x(i)) + f64::from(SQUARE) / 2.0;
        assert_eq!(mask.get_pixel(cx as u32, SQUARE_Y + SQUARE / 2)[0], 255);
        assert_eq!(mask.get_pixel(cx as u32, 2)[0], 0, "far above the square");
        if i == 6 {
            // Mid-sequence the temporal window is symmetric, so is the mask about the square.
            let got = centroid_x(&mask);
            assert!(
                (got - cx).abs() < 4.0,
                "frame {i}: centroid {got}, square {cx}"
            );
        }
    }
    // A second run replaces OUT/motion.
    fs::remove_file(input.join("frame_011.png")).unwrap();
    assert_ok(&motion(&input, &out, &[]));
    assert_eq!(names(&out.join("motion")).len(), 11);
}

#[test]
fn frames_are_read_in_natural_order() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    // f1..f12: in byte order f1, f10, f11, f12, f2 ... the far-right frames would sit next
    // to f1.
    write_frames(&input, 12, |i| format!("f{}.png", i + 1));
    let o = motion(&input, &out, &[]);
    assert_ok(&o);
    let mut expected: Vec<String> = (1..=12).map(|i| format!("f{i}.png")).collect();
    expected.sort();
    assert_eq!(names(&out.join("motion")), expected);
    let far_right = square_x(11) + SQUARE / 2;
    let y = SQUARE_Y + SQUARE / 2;
    let first = read_mask(&out.join("motion/f1.png"));
    let last = read_mask(&out.join("motion/f12.png"));
    assert_eq!(first.get_pixel(far_right, y)[0], 0);
    assert_eq!(last.get_pixel(far_right, y)[0], 255);
    let cx = f64::from(square_x(6) + SQUARE / 2);
    let got = centroid_x(&read_mask(&out.join("motion/f7.png")));
    assert!((got - cx).abs() < 4.0, "f7: centroid {got}, square {cx}");
}

#[test]
fn sixteen_bit_frames_work() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in16");
    let out = tmp.path().join("out");
    fs::create_dir_all(&input).unwrap();
    for i in 0..12 {
        let g = square_frame(i);
        let img: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(W, H, |x, y| Luma([u16::from(g.get_pixel(x, y)[0]) * 257]));
        img.save(input.join(format!("t{i:02}.png"))).unwrap();
    }
    // T scales with the square of the gain: 4 * 257^2.
    let o = motion(&input, &out, &["--threshold", "264196"]);
    assert_ok(&o);
    assert_eq!(names(&out.join("motion")).len(), 12);
    let mask = read_mask(&out.join("motion/t06.png"));
    let cx = f64::from(square_x(6) + SQUARE / 2);
    assert!((centroid_x(&mask) - cx).abs() < 4.0);
}

#[test]
fn colour_and_other_formats_are_read_as_grey() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    fs::create_dir_all(&input).unwrap();
    for i in 0..8 {
        let g = square_frame(i);
        let rgb = RgbImage::from_fn(W, H, |x, y| {
            let v = g.get_pixel(x, y)[0];
            Rgb([v, v, v])
        });
        // Mixed extensions and case; a non-image file is ignored.
        let name = match i % 3 {
            0 => format!("c{i}.PNG"),
            1 => format!("c{i}.bmp"),
            _ => format!("c{i}.Tif"),
        };
        rgb.save_with_format(
            input.join(&name),
            match i % 3 {
                0 => image::ImageFormat::Png,
                1 => image::ImageFormat::Bmp,
                _ => image::ImageFormat::Tiff,
            },
        )
        .unwrap();
    }
    fs::write(input.join("notes.txt"), "not a frame").unwrap();
    let o = motion(&input, &out, &[]);
    assert_ok(&o);
    let got = names(&out.join("motion"));
    assert_eq!(got.len(), 8, "{got:?}");
    assert!(got.contains(&"c2.png".to_string()));
    let mask = read_mask(&out.join("motion/c4.png"));
    let cx = f64::from(square_x(4) + SQUARE / 2);
    assert!((centroid_x(&mask) - cx).abs() < 4.0);
}

#[test]
fn empty_folder_is_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("empty");
    fs::create_dir_all(&input).unwrap();
    fs::write(input.join("readme.txt"), "no frames here").unwrap();
    let out = tmp.path().join("out");
    let o = motion(&input, &out, &[]);
    assert_fails(&o, &out, &["no images", "empty"]);
    assert!(!out.exists(), "OUT is not even created");
}

#[test]
fn missing_input_and_file_output_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let o = motion(&tmp.path().join("nope"), &out, &[]);
    assert_fails(&o, &out, &["nope", "does not exist"]);

    let file = tmp.path().join("file.png");
    square_frame(0).save(&file).unwrap();
    let o = motion(&file, &out, &[]);
    assert_fails(&o, &out, &["file.png", "not a folder"]);

    let input = tmp.path().join("in");
    write_frames(&input, 3, |i| format!("{i}.png"));
    let out_file = tmp.path().join("out_file");
    fs::write(&out_file, "x").unwrap();
    let o = motion(&input, &out_file, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("out_file"), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a folder"), "{}", stderr(&o));
}

#[test]
fn corrupt_file_is_named_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    write_frames(&input, 6, |i| format!("a{i}.png"));
    fs::write(
        input.join("bad.png"),
        b"this is not a PNG at all, just garbage bytes",
    )
    .unwrap();
    let o = motion(&input, &out, &[]);
    assert_fails(&o, &out, &["bad.png", "decode"]);
    assert!(!out.exists());

    // A previous OUT/motion survives a failed run untouched.
    fs::remove_file(input.join("bad.png")).unwrap();
    assert_ok(&motion(&input, &out, &[]));
    assert_eq!(names(&out.join("motion")).len(), 6);
    fs::write(input.join("bad.png"), b"garbage").unwrap();
    let o = motion(&input, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("bad.png"));
    assert_eq!(names(&out.join("motion")).len(), 6);
    assert_eq!(names(&out), ["motion"]);
}

#[test]
fn truncated_file_found_only_while_decoding_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    write_frames(&input, 10, |i| format!("a{i}.png"));
    // A valid header with the pixel data cut off: passes the header check, fails to decode.
    let path = input.join("a7.png");
    let bytes = fs::read(&path).unwrap();
    fs::write(&path, &bytes[..bytes.len() - 20]).unwrap();
    let o = motion(&input, &out, &[]);
    assert_fails(&o, &out, &["a7.png"]);
}

#[test]
fn mixed_sizes_are_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    write_frames(&input, 5, |i| format!("m{i}.png"));
    GrayImage::new(60, 48).save(input.join("m9.png")).unwrap();
    let o = motion(&input, &out, &[]);
    assert_fails(&o, &out, &["m9.png", "60x48", "96x64", "m0.png"]);
}

#[test]
fn mixed_bit_depths_are_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    write_frames(&input, 5, |i| format!("m{i}.png"));
    let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::new(W, H);
    img.save(input.join("m7.png")).unwrap();
    let o = motion(&input, &out, &[]);
    assert_fails(&o, &out, &["m7.png", "16-bit", "8-bit"]);
}

#[test]
fn config_file_is_used_and_bad_keys_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    write_frames(&input, 8, |i| format!("{i}.png"));

    let bad = tmp.path().join("bad.toml");
    fs::write(&bad, "n_at = 5\nthreshhold = 3.0\n").unwrap();
    let o = motion(&input, &out, &["--config", bad.to_str().unwrap()]);
    assert_fails(&o, &out, &["bad.toml", "threshhold", "line 2"]);

    let invalid = tmp.path().join("invalid.toml");
    fs::write(&invalid, "n_ds = 4\n").unwrap();
    let o = motion(&input, &out, &["--config", invalid.to_str().unwrap()]);
    assert_fails(&o, &out, &["n_ds"]);

    // A threshold so high in the file that nothing moves, overridden on the command line.
    let good = tmp.path().join("good.toml");
    fs::write(&good, "threshold = 1e12\nmin_area = 0\n").unwrap();
    assert_ok(&motion(&input, &out, &["--config", good.to_str().unwrap()]));
    let mask = read_mask(&out.join("motion/4.png"));
    assert!(mask.pixels().all(|p| p[0] == 0));
    let o = motion(
        &input,
        &out,
        &["--config", good.to_str().unwrap(), "--threshold", "4"],
    );
    assert_ok(&o);
    let mask = read_mask(&out.join("motion/4.png"));
    assert!(mask.pixels().any(|p| p[0] == 255));

    let o = motion(&input, &out, &["--config", "/nonexistent/flux.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("flux.toml"));
}

#[test]
fn two_inputs_with_one_stem_are_an_error() {
    let tmp = tempfile::tempdir().unwrap();
    let input = tmp.path().join("in");
    let out = tmp.path().join("out");
    write_frames(&input, 3, |i| format!("s{i}.png"));
    square_frame(1)
        .save_with_format(input.join("s1.bmp"), image::ImageFormat::Bmp)
        .unwrap();
    let o = motion(&input, &out, &[]);
    assert_fails(&o, &out, &["s1.png", "s1.bmp"]);
}

#[test]
fn demo_writes_report_and_contact_sheet() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = fluxtrack(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--frames",
        "20",
        "--size",
        "96x64",
    ]);
    assert_ok(&o);
    let report = out.join("report.html");
    assert!(
        stdout(&o).contains(&report.display().to_string()),
        "{}",
        stdout(&o)
    );
    let html = fs::read_to_string(&report).unwrap();
    for needle in [
        "src=\"contact_sheet.png\"",
        "Recall",
        "Precision",
        "F-measure",
        "TP",
        "n_at",
    ] {
        assert!(html.contains(needle), "{needle} not in the report");
    }
    let sheet = image::open(out.join("contact_sheet.png")).unwrap();
    // 5 columns (IR, trace, FGM, FGR, ground truth) and 6 rows of 96x64 cells with 4 px
    // gaps.
    assert_eq!(sheet.width(), 5 * 96 + 6 * 4);
    assert_eq!(sheet.height(), 6 * 64 + 7 * 4);
    for sub in ["ir", "rgb", "motion", "masks", "overlays", "gt_masks"] {
        let files = names(&out.join(sub));
        assert_eq!(files.len(), 20, "{sub}");
        assert_eq!(files[0], "000000.png");
        assert_eq!(files[19], "000019.png");
    }
    let gt = read_mask(&out.join("gt_masks/000010.png"));
    assert!(gt.pixels().any(|p| p[0] == 255));
    // The demo's ground truth is the generator's CDnet-coded mask.
    assert!(gt.pixels().all(|p| [0, 50, 170, 255].contains(&p[0])));
}

/// The value after `key` in the demo's summary line, e.g. `"FGR "` in "... FGR 0.987; ...".
fn summary_value(stdout: &str, key: &str) -> f64 {
    let rest = &stdout[stdout
        .find(key)
        .unwrap_or_else(|| panic!("{key} not in {stdout}"))
        + key.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .unwrap_or(rest.len());
    rest[..end]
        .parse()
        .unwrap_or_else(|e| panic!("{key}: {e} in {stdout}"))
}

/// The cells of every table of an HTML page (one list per table, header cells excluded).
fn table_cells(html: &str) -> Vec<Vec<String>> {
    html.split("<table>")
        .skip(1)
        .map(|t| {
            let t = &t[..t.find("</table>").unwrap()];
            t.split("<td")
                .skip(1)
                .map(|c| {
                    let c = &c[c.find('>').unwrap() + 1..];
                    c[..c.find("</td>").unwrap()].trim().to_string()
                })
                .collect()
        })
        .collect()
}

#[test]
fn demo_runs_the_whole_system_and_scores_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = fluxtrack(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--scene",
        "crossing",
        "--frames",
        "90",
        "--size",
        "320x240",
    ]);
    assert_ok(&o);
    let text = stdout(&o);
    // Measured: FGM 0.36 (the flux tensor's blobs are much larger than the objects), FGR
    // 0.99, MOTA 0.98.
    let (fgm, fgr, mota) = (
        summary_value(&text, "FGM "),
        summary_value(&text, "FGR "),
        summary_value(&text, "MOTA "),
    );
    assert!(fgr > 0.9, "{text}");
    assert!(fgm > 0.2 && fgm < fgr, "{text}");
    assert!(mota > 0.9, "{text}");

    let html = fs::read_to_string(out.join("report.html")).unwrap();
    let tables = table_cells(&html);
    // Parameters, mask scores, tracking scores, events, stage times.
    assert_eq!(tables.len(), 5, "{html}");
    for (k, cells) in tables.iter().enumerate() {
        assert!(!cells.is_empty(), "table {k} is empty");
        for c in cells {
            assert!(!c.is_empty() && c != "n/a", "table {k}: cell {c:?}");
        }
    }
    for needle in [
        "FGM",
        "FGR",
        "Recall",
        "Precision",
        "F-measure",
        "MOTA",
        "MOTP",
        "ID switches",
        "greedily",
        "merges",
        "src=\"overlays/",
    ] {
        assert!(html.contains(needle), "{needle} not in the report");
    }
    // The mask table: TP, FP, FN, recall, precision, F of FGM then FGR; the report's F of
    // FGR is the summary's.
    let masks = &tables[1];
    assert_eq!(masks.len(), 14);
    let f_fgr: f64 = masks[13].parse().unwrap();
    assert!((f_fgr - fgr).abs() < 1e-3, "{f_fgr} vs {fgr}");
    // The tracking table: three people, each found; the crossing merges and splits.
    let track = &tables[2];
    let (gt_objects, tracks): (usize, usize) =
        (track[9].parse().unwrap(), track[10].parse().unwrap());
    assert_eq!(gt_objects, 3, "{track:?}");
    assert!((3..=5).contains(&tracks), "{track:?}");
    let events = &tables[3];
    assert!(
        events[3].parse::<usize>().unwrap() >= 1,
        "no merge: {events:?}"
    );
    assert!(
        events[4].parse::<usize>().unwrap() >= 1,
        "no split: {events:?}"
    );

    for sub in ["ir", "rgb", "motion", "masks", "overlays", "gt_masks"] {
        assert_eq!(names(&out.join(sub)).len(), 90, "{sub}");
    }
    let overlay = image::open(out.join("overlays/000045.png")).unwrap();
    assert_eq!((overlay.width(), overlay.height()), (320, 240));
    let rows = mot_rows(&out.join("tracks.txt"));
    assert!(rows.len() > 200, "{} rows", rows.len());
    assert!(rows.iter().all(|r| (1..=90).contains(&r.0)));
    assert!(out.join("events.json").is_file());
}

#[test]
fn demo_rejects_bad_sizes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("demo");
    let o = fluxtrack(&["demo", "--out", out.to_str().unwrap(), "--size", "0x10"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("WIDTHxHEIGHT"), "{}", stderr(&o));
    let o = fluxtrack(&["demo", "--out", out.to_str().unwrap(), "--frames", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("--frames"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn help_lists_the_options() {
    let o = fluxtrack(&["motion", "--help"]);
    assert_ok(&o);
    let help = stdout(&o);
    for opt in [
        "--input",
        "--out",
        "--threads",
        "--config",
        "--n-ds",
        "--n-dt",
        "--n-as",
        "--n-at",
        "--threshold",
        "--closing-radius",
        "--no-fill-holes",
        "--min-area",
    ] {
        assert!(help.contains(opt), "{opt} missing from help");
    }
}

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

/// Parses MOTChallenge rows: (frame, id, x, y, w, h).
fn mot_rows(path: &Path) -> Vec<(u32, u32, f64, f64, f64, f64)> {
    fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap()).collect();
            (v[0] as u32, v[1] as u32, v[2], v[3], v[4], v[5])
        })
        .collect()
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
