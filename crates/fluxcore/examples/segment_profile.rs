//! Segments a generated scene for profiling: `segment_profile [scene] [repeats]`.

use fluxcore::flux::VideoView;
use fluxcore::synth::{scene, SceneName};
use fluxcore::{ColorView, FluxConfig, FluxTensor, FrameView, SegmentConfig, Segmenter};
use ndarray::Axis;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name: SceneName = args.first().map_or("crossing", |s| s.as_str()).parse()?;
    let repeats: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let s = scene(name, 120, 240, 320, 1)?;
    let mut ft = FluxTensor::new(FluxConfig::default())?;
    let (_, masks) = ft.process_video(VideoView::U8(s.ir.view()))?;
    let mut seg = Segmenter::new(SegmentConfig::default())?;
    let start = std::time::Instant::now();
    let (mut regions, mut iters, mut blobs, mut conv) = (0usize, 0usize, 0usize, 0usize);
    let mut checksum = 0u64;
    for _ in 0..repeats {
        for t in 0..s.ir.dim().0 {
            let (labels, st) = seg.segment(
                FrameView::U8(s.ir.index_axis(Axis(0), t)),
                Some(ColorView::U8(s.rgb.index_axis(Axis(0), t))),
                masks.index_axis(Axis(0), t),
            )?;
            regions += st.regions;
            checksum = labels.iter().enumerate().fold(checksum, |h, (i, &l)| {
                h.wrapping_mul(31)
                    .wrapping_add(u64::from(l) * (i as u64 + 1))
            });
            iters += st.iterations;
            blobs += st.blobs;
            conv += st.converged;
        }
    }
    let n = repeats * s.ir.dim().0;
    let dt = start.elapsed().as_secs_f64();
    println!(
        "{name}: {:.3} ms/frame, {:.2} regions/frame, {:.0} iterations/frame, {:.2} blobs/frame, {:.0}% converged, labels checksum {checksum:016x}",
        dt * 1e3 / n as f64,
        regions as f64 / n as f64,
        iters as f64 / n as f64,
        blobs as f64 / n as f64,
        100.0 * conv as f64 / blobs.max(1) as f64
    );
    Ok(())
}
