//! Bit-identity of the detector's traces and masks: checksums of `FluxTensor` results on
//! deterministic streams of every pixel type, sizes that exercise the tiling and the frame
//! edges. Recorded before the stage-folder restructure; any change of arithmetic shows here.
//!
//! The values hold for x86_64 CPUs with FMA (the hot loops fuse `a * b + c` there); on other
//! CPUs the test says so and checks nothing. To see the current values after an intended
//! change of results, run with `FLUXTRACK_GOLDEN=print`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::{FluxConfig, FluxTensor, FrameView};
use ndarray::Array2;

const EXPECTED: &[(&str, u64)] = &[
    ("u8 320x240 40", 0x7e092fcc5d035af6),
    ("u16 320x240 30", 0x8151657f185d9265),
    ("f32 320x240 30", 0xa552dbd4ddb1b5c0),
    ("u8 333x101 30", 0x6974748bc5e76a55),
    ("f32 70x30 30", 0x5eab2f43eb8e694b),
    ("u8 640x480 15", 0xdbd5397d04db18ee),
];

fn fnv1a(hash: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *hash ^= u64::from(b);
        *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// A scene value in `[0, 1]`: a bright square moving right, a dim one moving down, and
/// pseudo-random noise from a counter hash (no RNG crate, so the stream never changes).
fn scene_value(t: usize, y: usize, x: usize, h: usize, w: usize) -> f32 {
    let bx = (3 * t) % w.max(1);
    let by = h / 3;
    let mut v = 0.2;
    if x >= bx && x < bx + w / 8 + 2 && y >= by && y < by + h / 6 + 2 {
        v = 0.8;
    }
    let cy = (2 * t) % h.max(1);
    if x >= w / 2 && x < w / 2 + w / 10 + 2 && y >= cy && y < cy + h / 8 + 2 {
        v = 0.45;
    }
    let mut n = (t as u64) << 40 ^ (y as u64) << 20 ^ x as u64;
    n = n.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    n ^= n >> 29;
    let noise = (n % 1000) as f32 / 1000.0 - 0.5;
    (v + 0.04 * noise).clamp(0.0, 1.0)
}

fn run(kind: &str, h: usize, w: usize, frames: usize) -> u64 {
    let mut ft = FluxTensor::new(FluxConfig::paper()).unwrap();
    let mut hash = FNV_OFFSET;
    let mut record = |trace: ndarray::ArrayView2<f32>, mask: ndarray::ArrayView2<bool>| {
        for v in trace.iter() {
            fnv1a(&mut hash, &v.to_bits().to_le_bytes());
        }
        for &m in mask.iter() {
            fnv1a(&mut hash, &[u8::from(m)]);
        }
    };
    for t in 0..frames {
        let f = Array2::from_shape_fn((h, w), |(y, x)| scene_value(t, y, x, h, w));
        let out = match kind {
            "u8" => {
                let a = f.mapv(|v| (v * 255.0).round() as u8);
                ft.push(FrameView::U8(a.view()))
                    .unwrap()
                    .map(|r| r.to_owned())
            }
            "u16" => {
                let a = f.mapv(|v| (v * 65535.0).round() as u16);
                ft.push(FrameView::U16(a.view()))
                    .unwrap()
                    .map(|r| r.to_owned())
            }
            _ => {
                let a = f.mapv(|v| v * 255.0);
                ft.push(FrameView::F32(a.view()))
                    .unwrap()
                    .map(|r| r.to_owned())
            }
        };
        if let Some(r) = out {
            record(r.trace.view(), r.mask.view());
        }
    }
    for r in ft.flush() {
        record(r.trace.view(), r.mask.view());
    }
    hash
}

fn has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[test]
fn detector_traces_and_masks_are_unchanged() {
    if !has_fma() {
        eprintln!("skipped: the recorded checksums are for x86_64 with FMA");
        return;
    }
    let cases = [
        ("u8", 240, 320, 40),
        ("u16", 240, 320, 30),
        ("f32", 240, 320, 30),
        ("u8", 101, 333, 30),
        ("f32", 30, 70, 30),
        ("u8", 480, 640, 15),
    ];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let actual: Vec<(String, u64)> = pool.install(|| {
        cases
            .iter()
            .map(|&(k, h, w, n)| (format!("{k} {w}x{h} {n}"), run(k, h, w, n)))
            .collect()
    });
    let table: String = actual
        .iter()
        .map(|(name, v)| format!("    (\"{name}\", 0x{v:016x}),\n"))
        .collect();
    if std::env::var("FLUXTRACK_GOLDEN").as_deref() == Ok("print") {
        println!("const EXPECTED: &[(&str, u64)] = &[\n{table}];");
    }
    let expected: Vec<(String, u64)> = EXPECTED.iter().map(|&(n, v)| (n.to_string(), v)).collect();
    assert_eq!(actual, expected, "checksums changed; now:\n{table}");
}
