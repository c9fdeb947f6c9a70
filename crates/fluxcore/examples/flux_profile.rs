//! Pushes generated frames through the detector for profiling:
//! `flux_profile W H N [nopost] [owned]` (`nopost`: no closing, hole filling or area filter;
//! `owned`: copy each result into owned arrays, as fluxpy does).
//!
//! Runs inside a rayon pool, as fluxpy and the CLI do, so that the serial steps run on a
//! worker.

use fluxcore::{FluxConfig, FluxTensor, FrameView};
use ndarray::Array3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let nums: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let (w, h, n) = match nums[..] {
        [w, h, n] => (w, h, n),
        _ => (320, 240, 2000),
    };
    let video = Array3::from_shape_fn((16, h, w), |(t, y, x)| {
        let bg = 80 + ((x / 7 + y / 5) % 9) * 6 + (x * 31 + y * 17 + t * 7) % 5;
        let moving = (x + 400 - 3 * t) % 97 < 12 && (h / 3..h / 2).contains(&y);
        (bg + if moving { 60 } else { 0 }).min(255) as u8
    });
    let mut cfg = FluxConfig::default();
    if args.iter().any(|a| a == "nopost") {
        cfg.closing_radius = 0;
        cfg.fill_holes = false;
        cfg.min_area = 0;
    }
    let owned = args.iter().any(|a| a == "owned");
    let mut ft = FluxTensor::new(cfg)?;
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    let start = std::time::Instant::now();
    let mut on = 0usize;
    // FNV-style hash of the sampled traces' bits: equal only for bit-identical results.
    let mut checksum = 0xcbf2_9ce4_8422_2325u64;
    for i in 0..n {
        let frame = FrameView::U8(video.index_axis(ndarray::Axis(0), i % 16));
        // Counting every mask would be a tenth of the time at 1080p: sample one in 64.
        let pushed = pool.install(|| {
            ft.push(frame).map(|r| {
                r.map(|r| {
                    // The copy fluxpy makes of every result, in the pool as there.
                    let copy = owned.then(|| r.to_owned());
                    (r, copy.map(|c| c.mask[[0, 0]]))
                })
            })
        })?;
        if let Some((r, copied)) = pushed {
            on += usize::from(copied.unwrap_or(false));
            if i % 64 == 0 {
                on += 64 * r.mask.iter().filter(|&&m| m).count();
                checksum = r.trace.iter().fold(checksum, |c, v| {
                    (c ^ u64::from(v.to_bits())).wrapping_mul(0x100_0000_01b3)
                });
            }
        }
    }
    let dt = start.elapsed().as_secs_f64();
    println!(
        "{w}x{h}: {:.1} fps ({:.3} ms/frame), mean mask pixels {}, trace checksum {checksum:016x}",
        n as f64 / dt,
        1e3 * dt / n as f64,
        on / n.max(1)
    );
    Ok(())
}
