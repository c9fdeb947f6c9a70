//! End-to-end tests of the `fluxtrack` binary: `motion` and the help.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] fns

mod common;

use std::fs;

use common::*;
use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};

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
