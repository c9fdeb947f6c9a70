//! Segments a generated scene for profiling and tuning:
//! `segment_profile [scene] [repeats] [config.toml|-] [scale]` (scale 2: 640x480).
//!
//! Prints the time per frame, the contour work, a checksum of the labels (to check that a
//! speed change left the results bit-identical) and the F-measure of FGM and FGR against
//! the scene's ground truth (CDnet rules: 255 moving; 0 and 50 negative; 85 and 170
//! ignored). The optional TOML file is a pipeline configuration: its `[flux]` and
//! `[segment.*]` sections are used. RAYON_NUM_THREADS sets the workers.

use fluxcore::flux::VideoView;
use fluxcore::{ColorView, FluxTensor, FrameView, PipelineConfig, Segmenter};
use fluxsynth::{scene, SceneName};
use ndarray::{ArrayView2, Axis};

/// True positives, false positives and false negatives of `pred` against CDnet codes.
fn confusion(pred: impl Iterator<Item = bool>, gt: ArrayView2<'_, u8>) -> [usize; 3] {
    let mut c = [0usize; 3];
    for (p, &g) in pred.zip(gt.iter()) {
        match (p, g) {
            (true, 255) => c[0] += 1,
            (true, 0 | 50) => c[1] += 1,
            (false, 255) => c[2] += 1,
            _ => {}
        }
    }
    c
}

fn f_measure(c: [usize; 3]) -> f64 {
    let [tp, fp, fn_] = c.map(|v| v as f64);
    2.0 * tp / (2.0 * tp + fp + fn_).max(1.0)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name: SceneName = args.first().map_or("crossing", |s| s.as_str()).parse()?;
    let repeats: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let scale: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let cfg = match args.get(2).filter(|p| p.as_str() != "-") {
        Some(path) => PipelineConfig::from_toml_str(&std::fs::read_to_string(path)?)?,
        None => PipelineConfig::default(),
    };
    let s = scene(name, 120, 240 * scale, 320 * scale, 1)?;
    let mut ft = FluxTensor::new(cfg.flux)?;
    let (_, masks) = ft.process_video(VideoView::U8(s.ir.view()))?;
    let mut seg = Segmenter::new(cfg.segment)?;
    let (mut fgm_c, mut fgr_c) = ([0usize; 3], [0usize; 3]);
    // Inside a pool, as fluxpy and the CLI run it.
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    let start = std::time::Instant::now();
    let (mut regions, mut iters, mut blobs, mut conv) = (0usize, 0usize, 0usize, 0usize);
    let mut checksum = 0u64;
    for r in 0..repeats {
        for t in 0..s.ir.dim().0 {
            let motion = masks.index_axis(Axis(0), t);
            let (ir, rgb) = (s.ir.index_axis(Axis(0), t), s.rgb.index_axis(Axis(0), t));
            let (labels, st) =
                pool.install(|| seg.segment(FrameView::U8(ir), Some(ColorView::U8(rgb)), motion))?;
            regions += st.regions;
            checksum = labels.iter().enumerate().fold(checksum, |h, (i, &l)| {
                h.wrapping_mul(31)
                    .wrapping_add(u64::from(l) * (i as u64 + 1))
            });
            iters += st.iterations;
            blobs += st.blobs;
            conv += st.converged;
            if r == 0 {
                let gt = s.cdnet.index_axis(Axis(0), t);
                let add = |a: [usize; 3], b: [usize; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
                fgm_c = add(fgm_c, confusion(motion.iter().copied(), gt));
                fgr_c = add(fgr_c, confusion(labels.iter().map(|&l| l > 0), gt));
            }
        }
    }
    let n = repeats * s.ir.dim().0;
    let dt = start.elapsed().as_secs_f64();
    println!(
        "{name}: {:.3} ms/frame, {:.2} regions/frame, {:.0} iterations/frame, {:.2} blobs/frame, {:.0}% converged, F(FGM) {:.4}, F(FGR) {:.4}, labels checksum {checksum:016x}",
        dt * 1e3 / n as f64,
        regions as f64 / n as f64,
        iters as f64 / n as f64,
        blobs as f64 / n as f64,
        100.0 * conv as f64 / blobs.max(1) as f64,
        f_measure(fgm_c),
        f_measure(fgr_c),
    );
    Ok(())
}
