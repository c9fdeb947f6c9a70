//! Pushes generated frames through the detector for profiling:
//! `flux_profile W H N [nopost] [owned]` (`nopost`: no closing, hole filling or area filter;
//! `owned`: each result into fresh arrays through `push_into`, as fluxpy does).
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
        let sampled = i % 64 == 0;
        if owned {
            // What fluxpy's push does: fresh output arrays, filled by push_into.
            let (mut trace, mut mask) = (vec![0.0f32; w * h], vec![false; w * h]);
            let ready = pool.install(|| ft.push_into(frame, &mut trace, &mut mask))?;
            if ready.is_some() && sampled {
                tally(&trace, &mask, &mut on, &mut checksum);
            }
        } else if let Some(r) = pool.install(|| ft.push(frame))? {
            if let (true, Some(trace), Some(mask)) =
                (sampled, r.trace.as_slice(), r.mask.as_slice())
            {
                tally(trace, mask, &mut on, &mut checksum);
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

/// Adds a sampled result to the mask-pixel count (standing for 64 frames) and the checksum.
fn tally(trace: &[f32], mask: &[bool], on: &mut usize, checksum: &mut u64) {
    *on += 64 * mask.iter().filter(|&&m| m).count();
    *checksum = trace.iter().fold(*checksum, |c, v| {
        (c ^ u64::from(v.to_bits())).wrapping_mul(0x100_0000_01b3)
    });
}
