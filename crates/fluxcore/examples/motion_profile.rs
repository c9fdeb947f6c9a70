//! Times the motion stage's parts on a generated scene, as the pipeline runs them:
//! `motion_profile [SCENE] [W H] [FRAMES] [REPEATS]` prints the fps of the IR flux tensor,
//! of the visible detector (`ColorMotion::push`) and of the fusion (`fuse`) separately, and a
//! checksum of the fused masks (equal only for identical masks); then the time of the
//! stage as the pipeline runs it (the two detectors side by side, then the fusion) against
//! the IR detector alone on the same frames.
//!
//! Runs inside a rayon pool, as fluxpy and the CLI do.

use std::time::{Duration, Instant};

use fluxcore::{
    ColorMotion, ColorView, FluxConfig, FluxTensor, FrameView, IrFrame, MotionConfig, Threshold,
};
use fluxsynth::{scene, SceneName};
use ndarray::Axis;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name: SceneName = args
        .first()
        .map_or(Ok(SceneName::Crossing), |a| a.parse())?;
    let nums: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let (w, h) = match nums[..] {
        [w, h, ..] => (w, h),
        _ => (320, 240),
    };
    let frames = nums.get(2).copied().unwrap_or(300);
    let repeats = nums.get(3).copied().unwrap_or(3);
    let s = scene(name, frames, h, w, 0)?;
    let pool = rayon::ThreadPoolBuilder::new().build()?;
    let flux_cfg = FluxConfig {
        threshold: Threshold::Auto,
        ..FluxConfig::default()
    };
    for run in 0..repeats {
        let mut ir_flux = FluxTensor::new(flux_cfg.clone())?;
        let mut color = ColorMotion::new(MotionConfig::default(), &flux_cfg)?;
        let (mut t_ir, mut t_rgb, mut t_fuse) = (Duration::ZERO, Duration::ZERO, Duration::ZERO);
        let mut checksum = 0xcbf2_9ce4_8422_2325u64;
        let mut fused_frames = 0usize;
        pool.install(|| -> Result<(), fluxcore::Error> {
            for t in 0..frames {
                let ir = FrameView::U8(s.ir.index_axis(Axis(0), t));
                let rgb = ColorView::U8(s.rgb.index_axis(Axis(0), t));
                let t0 = Instant::now();
                let out = ir_flux.push(ir)?;
                let t1 = Instant::now();
                let visible = color.push(rgb)?;
                let t2 = Instant::now();
                t_ir += t1 - t0;
                t_rgb += t2 - t1;
                let Some(r) = out else { continue };
                if !visible {
                    continue;
                }
                let i = usize::try_from(r.index).unwrap_or(0);
                let ir_t = IrFrame {
                    frame: FrameView::U8(s.ir.index_axis(Axis(0), i)),
                    noise_sigma: r.noise_sigma,
                };
                let rgb_t = ColorView::U8(s.rgb.index_axis(Axis(0), i));
                let t3 = Instant::now();
                let fused = color.fuse(r.mask, Some(ir_t), rgb_t);
                t_fuse += t3.elapsed();
                fused_frames += 1;
                for (k, &m) in fused.iter().enumerate() {
                    if m {
                        checksum = (checksum ^ k as u64).wrapping_mul(0x100_0000_01b3);
                    }
                }
            }
            Ok(())
        })?;
        let fps = |d: Duration| frames as f64 / d.as_secs_f64().max(1e-9);
        let fuse_fps = fused_frames as f64 / t_fuse.as_secs_f64().max(1e-9);
        let (t_alone, t_joined) = pool.install(|| stage_times(&s, &flux_cfg, frames))?;
        println!(
            "run {run}: {name:?} {w}x{h}: IR flux {:.0} fps, visible {:.0} fps, fusion {:.0} fps, \
             motion stage {:.0} fps; fused masks {checksum:016x}",
            fps(t_ir),
            fps(t_rgb),
            fuse_fps,
            fps(t_ir + t_rgb + t_fuse),
        );
        println!(
            "run {run}: as the pipeline runs them: IR alone {:.0} fps, fused stage {:.0} fps \
             ({:.2}x the IR detector's time)",
            fps(t_alone),
            fps(t_joined),
            t_joined.as_secs_f64() / t_alone.as_secs_f64().max(1e-9),
        );
    }
    Ok(())
}

/// The time of the IR detector alone over the scene, then of the fused stage as the
/// pipeline runs it: the two detectors side by side (`rayon::join`), then the fusion.
fn stage_times(
    s: &fluxsynth::Scene,
    flux_cfg: &FluxConfig,
    frames: usize,
) -> Result<(Duration, Duration), fluxcore::Error> {
    let mut alone = FluxTensor::new(flux_cfg.clone())?;
    let t0 = Instant::now();
    for t in 0..frames {
        std::hint::black_box(alone.push(FrameView::U8(s.ir.index_axis(Axis(0), t)))?);
    }
    let t_alone = t0.elapsed();
    let mut ir_flux = FluxTensor::new(flux_cfg.clone())?;
    let mut color = ColorMotion::new(MotionConfig::default(), flux_cfg)?;
    let t0 = Instant::now();
    for t in 0..frames {
        let ir = FrameView::U8(s.ir.index_axis(Axis(0), t));
        let rgb = ColorView::U8(s.rgb.index_axis(Axis(0), t));
        let (out, visible) = rayon::join(|| ir_flux.push(ir), || color.push(rgb));
        let (Some(r), true) = (out?, visible?) else {
            continue;
        };
        let i = usize::try_from(r.index).unwrap_or(0);
        let ir_t = IrFrame {
            frame: FrameView::U8(s.ir.index_axis(Axis(0), i)),
            noise_sigma: r.noise_sigma,
        };
        std::hint::black_box(color.fuse(
            r.mask,
            Some(ir_t),
            ColorView::U8(s.rgb.index_axis(Axis(0), i)),
        ));
    }
    Ok((t_alone, t0.elapsed()))
}
