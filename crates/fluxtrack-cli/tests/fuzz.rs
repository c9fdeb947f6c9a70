//! Property-based fuzzing of image decoding and folder reading (#19, "Keep it that way"):
//! folders of valid, truncated, corrupted, random and empty files with image extensions,
//! of mixed sizes and bit depths, through `fluxtrack motion`. Every run either succeeds
//! (one mask per frame) or fails cleanly: exit code 1, an `error: ` message naming one of
//! the files, no panic, nothing half-written; and it ends within a time limit.
//!
//! CI runs `PROPTEST_CASES` folders (48 by default, under a second in release; 1500 took
//! 25 s on 2 cores); the long run is `PROPTEST_CASES=5000 cargo test --release -p fluxtrack
//! --test fuzz`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::io::Cursor;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use image::{DynamicImage, ImageBuffer, ImageFormat};
use proptest::prelude::*;
use proptest::test_runner::Config;

use common::{assert_fails, names, stderr};

/// Longest a run over a few tiny files may take before it counts as a hang.
const TIME_LIMIT: Duration = Duration::from_secs(60);

/// Pixel layouts the encoders are asked for (each format takes the ones it supports).
#[derive(Debug, Clone, Copy)]
enum Layout {
    L8,
    L16,
    La8,
    Rgb8,
    Rgba8,
    Rgb16,
    Rgb32F,
}

/// An image of `w x h` with a gradient and a `seed`-dependent offset, in `layout`.
fn image(w: u32, h: u32, layout: Layout, seed: u8) -> DynamicImage {
    let v = |x: u32, y: u32| (x * 7 + y * 13 + u32::from(seed)) % 256;
    match layout {
        Layout::L8 => DynamicImage::ImageLuma8(ImageBuffer::from_fn(w, h, |x, y| {
            image::Luma([v(x, y) as u8])
        })),
        Layout::L16 => DynamicImage::ImageLuma16(ImageBuffer::from_fn(w, h, |x, y| {
            image::Luma([(v(x, y) * 257) as u16])
        })),
        Layout::La8 => DynamicImage::ImageLumaA8(ImageBuffer::from_fn(w, h, |x, y| {
            image::LumaA([v(x, y) as u8, 200])
        })),
        Layout::Rgb8 => DynamicImage::ImageRgb8(ImageBuffer::from_fn(w, h, |x, y| {
            let c = v(x, y) as u8;
            image::Rgb([c, c / 2, 255 - c])
        })),
        Layout::Rgba8 => DynamicImage::ImageRgba8(ImageBuffer::from_fn(w, h, |x, y| {
            let c = v(x, y) as u8;
            image::Rgba([c, c, c, 255])
        })),
        Layout::Rgb16 => DynamicImage::ImageRgb16(ImageBuffer::from_fn(w, h, |x, y| {
            let c = (v(x, y) * 257) as u16;
            image::Rgb([c, c, c])
        })),
        Layout::Rgb32F => DynamicImage::ImageRgb32F(ImageBuffer::from_fn(w, h, |x, y| {
            let c = v(x, y) as f32 / 255.0;
            image::Rgb([c, c, c])
        })),
    }
}

/// The bytes of `img` as `format`, or `None` where the encoder does not take the layout.
fn encode(img: &DynamicImage, format: ImageFormat) -> Option<Vec<u8>> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, format).ok()?;
    Some(out.into_inner())
}

/// What one file holds.
#[derive(Debug, Clone)]
enum Content {
    /// A valid image, then `Damage` applied to its bytes.
    Image {
        size: (u32, u32),
        layout: Layout,
        format: ImageFormat,
        damage: Damage,
    },
    /// Arbitrary bytes (often no known format at all).
    Random(Vec<u8>),
    /// Zero bytes.
    Empty,
}

#[derive(Debug, Clone)]
enum Damage {
    None,
    /// Cut to this fraction of its length.
    Truncate(f64),
    /// These (position fraction, xor) byte flips.
    Flip(Vec<(f64, u8)>),
    /// Random bytes appended.
    Append(Vec<u8>),
}

impl Content {
    fn bytes(&self, seed: u8) -> Vec<u8> {
        match self {
            Content::Empty => Vec::new(),
            Content::Random(b) => b.clone(),
            Content::Image {
                size: (w, h),
                layout,
                format,
                damage,
            } => {
                let img = image(*w, *h, *layout, seed);
                // Formats that do not take the layout get it as 8-bit RGB (always
                // encodable), so the folder still holds a real image of that format.
                let Some(mut b) = encode(&img, *format)
                    .or_else(|| encode(&DynamicImage::ImageRgb8(img.to_rgb8()), *format))
                else {
                    return Vec::new();
                };
                match damage {
                    Damage::None => {}
                    Damage::Truncate(f) => b.truncate((b.len() as f64 * f) as usize),
                    Damage::Flip(flips) => {
                        let n = b.len();
                        for &(at, x) in flips {
                            let i = ((n as f64 * at) as usize).min(n.saturating_sub(1));
                            if let Some(v) = b.get_mut(i) {
                                *v ^= x;
                            }
                        }
                    }
                    Damage::Append(extra) => b.extend_from_slice(extra),
                }
                b
            }
        }
    }
}

fn layout() -> impl Strategy<Value = Layout> {
    prop::sample::select(vec![
        Layout::L8,
        Layout::L8,
        Layout::L16,
        Layout::La8,
        Layout::Rgb8,
        Layout::Rgba8,
        Layout::Rgb16,
        Layout::Rgb32F,
    ])
}

fn format() -> impl Strategy<Value = ImageFormat> {
    prop::sample::select(vec![
        ImageFormat::Png,
        ImageFormat::Png,
        ImageFormat::Bmp,
        ImageFormat::Tiff,
        ImageFormat::Jpeg,
    ])
}

fn damage() -> impl Strategy<Value = Damage> {
    prop_oneof![
        8 => Just(Damage::None),
        2 => (0.0f64..1.0).prop_map(Damage::Truncate),
        2 => prop::collection::vec((0.0f64..1.0, 1u8..=255), 1..6).prop_map(Damage::Flip),
        1 => prop::collection::vec(any::<u8>(), 1..64).prop_map(Damage::Append),
    ]
}

/// One file: usually an image of the folder's `base` size and layout (so that decoding,
/// not only the header check, is reached), sometimes of another size or layout.
fn content(base: ((u32, u32), Layout, ImageFormat)) -> impl Strategy<Value = Content> {
    let (size, base_layout, base_format) = base;
    prop_oneof![
        6 => damage().prop_map(move |damage| Content::Image {
            size,
            layout: base_layout,
            format: base_format,
            damage,
        }),
        2 => ((1u32..24, 1u32..24), layout(), format(), damage()).prop_map(
            |(size, layout, format, damage)| Content::Image { size, layout, format, damage }
        ),
        1 => prop::collection::vec(any::<u8>(), 0..256).prop_map(Content::Random),
        1 => Just(Content::Empty),
    ]
}

/// A folder: 1 to 6 files, each with a name of one of the image extensions (not
/// necessarily its format's).
fn folder() -> impl Strategy<Value = Vec<(String, Content)>> {
    ((8u32..40, 8u32..40), layout(), format())
        .prop_flat_map(|base| {
            prop::collection::vec(
                (
                    content(base),
                    prop::sample::select(vec!["png", "PNG", "bmp", "tif", "tiff", "jpg"]),
                ),
                1..7,
            )
        })
        .prop_map(|files| {
            files
                .into_iter()
                .enumerate()
                .map(|(i, (c, ext))| (format!("frame{i:02}.{ext}"), c))
                .collect()
        })
}

/// Cases from `PROPTEST_CASES`, else `default`.
fn cases(default: u32) -> Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default);
    Config {
        cases,
        // Shrinking reruns the binary many times; a short, readable case is enough.
        max_shrink_iters: 64,
        ..Config::default()
    }
}

/// Runs `fluxtrack motion` on `input`, killing it past [`TIME_LIMIT`].
fn motion_within_limit(input: &Path, out: &Path) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fluxtrack"))
        .args(["motion", "--input", input.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > TIME_LIMIT {
            child.kill().unwrap();
            panic!(
                "fluxtrack motion ran past {TIME_LIMIT:?} on {}",
                input.display()
            );
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.wait_with_output().unwrap()
}

proptest! {
    #![proptest_config(cases(48))]

    #[test]
    fn motion_over_arbitrary_files_succeeds_or_names_the_file(files in folder()) {
        let dir = tempfile::tempdir().unwrap();
        let (input, out) = (dir.path().join("in"), dir.path().join("out"));
        std::fs::create_dir(&input).unwrap();
        for (i, (name, content)) in files.iter().enumerate() {
            std::fs::write(input.join(name), content.bytes(i as u8)).unwrap();
        }
        let o = motion_within_limit(&input, &out);
        if o.status.success() {
            // One mask per input frame.
            prop_assert_eq!(names(&out.join("motion")).len(), files.len());
        } else {
            // A clean failure, naming one of the files.
            assert_fails(&o, &out, &[]);
            let err = stderr(&o);
            prop_assert!(
                files.iter().any(|(name, _)| err.contains(name.as_str())),
                "no file named in: {}", err
            );
        }
    }
}
