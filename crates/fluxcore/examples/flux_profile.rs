//! Pushes generated frames through the detector for profiling: `flux_profile W H N`.

use fluxcore::{FluxConfig, FluxTensor, FrameView};
use ndarray::Array3;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (w, h, n) = match args[..] {
        [w, h, n] => (w, h, n),
        _ => (320, 240, 2000),
    };
    let video = Array3::from_shape_fn((16, h, w), |(t, y, x)| {
        let bg = 80 + ((x / 7 + y / 5) % 9) * 6 + (x * 31 + y * 17 + t * 7) % 5;
        let moving = (x + 400 - 3 * t) % 97 < 12 && (h / 3..h / 2).contains(&y);
        (bg + if moving { 60 } else { 0 }).min(255) as u8
    });
    let mut ft = FluxTensor::new(FluxConfig::default())?;
    let start = std::time::Instant::now();
    let mut on = 0usize;
    for i in 0..n {
        if let Some(r) = ft.push(FrameView::U8(video.index_axis(ndarray::Axis(0), i % 16)))? {
            on += r.mask.iter().filter(|&&m| m).count();
        }
    }
    let dt = start.elapsed().as_secs_f64();
    println!(
        "{w}x{h}: {:.1} fps ({:.3} ms/frame), mean mask pixels {}",
        n as f64 / dt,
        1e3 * dt / n as f64,
        on / n.max(1)
    );
    Ok(())
}
