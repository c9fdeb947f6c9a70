//! `fluxtrack demo`: the whole system on a generated registered IR + RGB scene with ground
//! truth (default "crossing"): motion detection, segmentation and tracking by
//! [`Pipeline`], the masks FGM and FGR scored the CDnet way, the tracks scored the CLEAR
//! MOT way against the scene's boxes, with frames, masks, track overlays, a contact sheet
//! and an HTML report.

mod mot;
mod report;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::Args;
use fluxcore::{
    ColorView, FluxConfig, FluxFrameRef, FluxTensor, FrameOutput, FrameView, Pipeline,
    PipelineConfig, StageTimes, TrackingSummary,
};
use fluxsynth::{self as synth, Scene};
use ndarray::{Array2, Array3, ArrayView2, Axis};
use rayon::prelude::*;

use crate::config::FluxArgs;
use crate::error::{CliError, Result};
use crate::io::{self, Staging};
use crate::track::{draw_overlay, events_json, extend_trails, mot_text, Trails};
pub use mot::MotScores;
use mot::Obs;

/// Frames shown in the contact sheet (fewer when the sequence is shorter).
const SHEET_ROWS: usize = 6;
/// Gap between the contact sheet's cells, in pixels, and its grey level.
const SHEET_GAP: usize = 4;
const SHEET_GAP_LEVEL: u8 = 96;
/// Columns of the contact sheet: IR, trace, FGM, FGR, ground truth.
const SHEET_COLUMNS: usize = 5;
/// Largest sequence the demo generates (frames x height x width).
const MAX_PIXELS: usize = 1 << 30;
/// Smallest IoU of a track's box with a ground-truth box for a match.
const MIN_IOU: f64 = 0.5;

/// Options of `fluxtrack demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Output folder (created if needed): ir/, rgb/, motion/ (FGM), masks/ (FGR),
    /// overlays/ and gt_masks/ (NNNNNN.png from 000000), tracks.txt, events.json,
    /// contact_sheet.png and report.html
    #[arg(long, short, value_name = "DIR", default_value = "fluxtrack_demo")]
    pub out: PathBuf,
    /// Generated scene (crossing, side_by_side, shadows, camouflage, traffic, noisy, cold,
    /// stop_and_go)
    #[arg(long, value_name = "NAME", default_value = "crossing", value_parser = parse_scene)]
    pub scene: synth::SceneName,
    /// Number of frames to generate
    #[arg(long, value_name = "N", default_value_t = 120)]
    pub frames: usize,
    /// Frame size, WIDTHxHEIGHT (object sizes scale with it)
    #[arg(long, value_name = "WxH", default_value = "320x240", value_parser = parse_size)]
    pub size: Size,
    /// Seed of the generated noise (the background and the motion are the same for every
    /// seed)
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (0 = one per core)
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Detector settings.
    #[command(flatten)]
    pub flux: FluxArgs,
}

/// Parses a scene name of `fluxsynth` (the error lists the valid names).
pub fn parse_scene(s: &str) -> std::result::Result<synth::SceneName, String> {
    s.parse()
        .map_err(|e| crate::synth::synth_error(e).to_string())
}

/// A frame size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

/// Parses `WIDTHxHEIGHT` (e.g. `320x240`), both at least 1.
pub fn parse_size(s: &str) -> std::result::Result<Size, String> {
    let bad = || format!("expected WIDTHxHEIGHT with both at least 1, e.g. 320x240; got {s:?}");
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(bad)
        .map(|(w, h)| (w.trim(), h.trim()))?;
    let width: usize = w.parse().map_err(|_| bad())?;
    let height: usize = h.parse().map_err(|_| bad())?;
    if width == 0 || height == 0 {
        return Err(bad());
    }
    Ok(Size { width, height })
}

/// Pixel counts of a mask against ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Scores {
    /// Object pixels detected.
    pub tp: u64,
    /// Background pixels detected.
    pub fp: u64,
    /// Object pixels missed.
    pub fn_: u64,
    /// Background pixels left alone.
    pub tn: u64,
}

impl Scores {
    /// Adds the counts of one mask against its ground truth.
    ///
    /// `truth` holds CDnet codes: 255 object (positive), 0 background and 50 cast shadow
    /// (negative), 170 boundary band and 85 outside the ROI (not scored).
    pub fn add(&mut self, mask: ArrayView2<'_, bool>, truth: ArrayView2<'_, u8>) {
        for (&m, &code) in mask.iter().zip(truth.iter()) {
            let g = match code {
                synth::CDNET_OBJECT => true,
                synth::CDNET_BACKGROUND | synth::CDNET_SHADOW => false,
                _ => continue,
            };
            match (m, g) {
                (true, true) => self.tp += 1,
                (true, false) => self.fp += 1,
                (false, true) => self.fn_ += 1,
                (false, false) => self.tn += 1,
            }
        }
    }

    fn ratio(num: u64, den: u64) -> Option<f64> {
        (den > 0).then(|| num as f64 / den as f64)
    }

    /// TP / (TP + FN); `None` without object pixels.
    pub fn recall(&self) -> Option<f64> {
        Self::ratio(self.tp, self.tp + self.fn_)
    }

    /// TP / (TP + FP); `None` when nothing was detected.
    pub fn precision(&self) -> Option<f64> {
        Self::ratio(self.tp, self.tp + self.fp)
    }

    /// Harmonic mean of recall and precision; `None` when either is undefined.
    pub fn f_measure(&self) -> Option<f64> {
        let (r, p) = (self.recall()?, self.precision()?);
        Some(if r + p > 0.0 {
            2.0 * r * p / (r + p)
        } else {
            0.0
        })
    }
}

/// What `fluxtrack demo` produced.
#[derive(Debug, Clone)]
pub struct DemoSummary {
    /// Frames generated.
    pub frames: usize,
    /// Frame size.
    pub size: Size,
    /// Scores of the motion masks FGM over all frames.
    pub fgm: Scores,
    /// Scores of the object masks FGR over all frames.
    pub fgr: Scores,
    /// Tracking scores against the scene's ground-truth boxes.
    pub mot: MotScores,
    /// Time spent inside the pipeline (all stages).
    pub pipeline: Duration,
    /// The HTML report.
    pub report: PathBuf,
}

/// A frame index and the trace `trace(J_F)` of that frame.
type Trace = (usize, Array2<f32>);

/// The pipeline's results on the whole scene.
struct PipelineRun {
    /// Motion masks FGM, `frames x height x width`.
    motion: Array3<bool>,
    /// Object masks FGR (pixels of a kept region).
    objects: Array3<bool>,
    /// Track overlays, RGB row-major, one per frame.
    overlays: Vec<Vec<u8>>,
    summary: TrackingSummary,
    times: StageTimes,
}

/// Runs the whole system on IR + RGB, keeping every mask and drawing every overlay.
fn run_pipeline(scene: &Scene, config: PipelineConfig) -> Result<PipelineRun> {
    let (n, h, w) = scene.ir.dim();
    let mut pipeline = Pipeline::new(config)?;
    let mut motion = Array3::from_elem((n, h, w), false);
    let mut objects = Array3::from_elem((n, h, w), false);
    let mut overlays = vec![Vec::new(); n];
    let mut trails = Trails::new();
    let mut keep = |f: &FrameOutput<'_>| -> Result<()> {
        let t = f.index as usize;
        if t >= n {
            return Err(CliError::Internal(format!("result for unknown frame {t}")));
        }
        motion.index_axis_mut(Axis(0), t).assign(&f.motion);
        objects
            .index_axis_mut(Axis(0), t)
            .zip_mut_with(&f.regions, |m, &r| *m = r != 0);
        extend_trails(&mut trails, f.objects);
        overlays[t] = draw_overlay(scene.rgb.index_axis(Axis(0), t), f.ids, f.objects, &trails);
        Ok(())
    };
    for t in 0..n {
        io::check_interrupted()?;
        let ir = FrameView::U8(scene.ir.index_axis(Axis(0), t));
        let rgb = ColorView::U8(scene.rgb.index_axis(Axis(0), t));
        if let Some(f) = pipeline.update(ir, Some(rgb))? {
            keep(&f)?;
        }
    }
    let (tail, summary) = pipeline.finish()?;
    for f in &tail {
        keep(&f.view())?;
    }
    Ok(PipelineRun {
        motion,
        objects,
        overlays,
        summary,
        times: pipeline.stage_times(),
    })
}

/// The traces `trace(J_F)` of the frames `picks`, and the largest trace of the sequence.
/// The pipeline keeps no traces, so the contact sheet gets them from a detector of its own
/// with the same settings.
fn traces(video: &Array3<u8>, config: &FluxConfig, picks: &[usize]) -> Result<(Vec<Trace>, f32)> {
    let mut ft = FluxTensor::new(config.clone())?;
    let mut traces: Vec<Trace> = Vec::with_capacity(picks.len());
    let mut trace_max = 0f32;
    let mut store = |r: FluxFrameRef<'_>| {
        trace_max = r.trace.iter().fold(trace_max, |m, &v| m.max(v));
        if picks.contains(&(r.index as usize)) {
            traces.push((r.index as usize, r.trace.to_owned()));
        }
    };
    for frame in video.axis_iter(Axis(0)) {
        if let Some(r) = ft.push(FrameView::U8(frame))? {
            store(r);
        }
    }
    ft.flush_each(&mut store);
    traces.sort_by_key(|(i, _)| *i);
    Ok((traces, trace_max))
}

/// The scene's ground-truth boxes and the tracks, as boxes for the CLEAR MOT scores.
fn mot_scores(scene: &Scene, summary: &TrackingSummary) -> MotScores {
    let truth: Vec<Obs> = scene
        .boxes
        .iter()
        .map(|b| Obs {
            frame: b.frame,
            id: u64::from(b.id),
            x0: b.x,
            y0: b.y,
            x1: b.x + b.w,
            y1: b.y + b.h,
        })
        .collect();
    let tracks: Vec<Obs> = summary
        .trajectories
        .iter()
        .flat_map(|t| {
            t.observations.iter().map(|o| Obs {
                frame: o.frame as usize,
                id: t.id,
                x0: o.object.bbox.x0,
                y0: o.object.bbox.y0,
                x1: o.object.bbox.x1,
                y1: o.object.bbox.y1,
            })
        })
        .collect();
    mot::score(&truth, &tracks, MIN_IOU)
}

/// Checks the arguments and generates the scene.
fn generate(args: &DemoArgs) -> Result<Scene> {
    let Size { width, height } = args.size;
    let n = args.frames;
    if n == 0 {
        return Err(CliError::Usage("--frames must be at least 1".into()));
    }
    if n.saturating_mul(width).saturating_mul(height) > MAX_PIXELS {
        return Err(CliError::Usage(format!(
            "{n} frames of {width}x{height} is too large for the demo (at most {MAX_PIXELS} \
             pixels in all)"
        )));
    }
    synth::scene(args.scene, n, height, width, args.seed).map_err(crate::synth::synth_error)
}

/// Writes the frame folders (each appears only when complete) and the contact sheet.
fn write_frames(out: &Path, scene: &Scene, run: &PipelineRun, sheet: &Array2<u8>) -> Result<()> {
    let (n, height, width) = scene.ir.dim();
    let [ir, rgb, motion, masks, overlays, gt] =
        ["ir", "rgb", "motion", "masks", "overlays", "gt_masks"];
    let dirs = [
        Staging::create(out, ir)?,
        Staging::create(out, rgb)?,
        Staging::create(out, motion)?,
        Staging::create(out, masks)?,
        Staging::create(out, overlays)?,
        Staging::create(out, gt)?,
    ];
    let mask_bytes = |m: ArrayView2<'_, bool>| -> Vec<u8> {
        let mut px = Vec::with_capacity(m.len());
        io::extend_mask_bytes(&mut px, m, |v| v);
        px
    };
    let plane = |a: ArrayView2<'_, u8>| -> Vec<u8> { a.iter().copied().collect() };
    (0..n).into_par_iter().try_for_each(|t| -> Result<()> {
        let name = frame_name(t);
        let at = |k: usize| dirs[k].path().join(&name);
        io::write_gray8(
            &at(0),
            width,
            height,
            &plane(scene.ir.index_axis(Axis(0), t)),
        )?;
        let colour: Vec<u8> = scene.rgb.index_axis(Axis(0), t).iter().copied().collect();
        io::write_rgb8(&at(1), width, height, &colour)?;
        let fgm = mask_bytes(run.motion.index_axis(Axis(0), t));
        io::write_gray8(&at(2), width, height, &fgm)?;
        let fgr = mask_bytes(run.objects.index_axis(Axis(0), t));
        io::write_gray8(&at(3), width, height, &fgr)?;
        io::write_rgb8(&at(4), width, height, &run.overlays[t])?;
        io::write_gray8(
            &at(5),
            width,
            height,
            &plane(scene.cdnet.index_axis(Axis(0), t)),
        )?;
        Ok(())
    })?;
    let sheet_pixels: Vec<u8> = sheet.iter().copied().collect();
    io::write_gray8_atomic(
        &out.join("contact_sheet.png"),
        sheet.ncols(),
        sheet.nrows(),
        &sheet_pixels,
    )?;
    for dir in dirs {
        dir.commit()?;
    }
    Ok(())
}

/// File name of frame `t` in every folder of the demo.
fn frame_name(t: usize) -> String {
    format!("{t:06}.png")
}

/// Runs `fluxtrack demo`.
pub fn run(args: &DemoArgs) -> Result<DemoSummary> {
    let flux = args.flux.resolve()?;
    let scene = generate(args)?;
    let n = args.frames;
    let picks = pick_frames(n, SHEET_ROWS);
    let config = PipelineConfig {
        flux: flux.clone(),
        ..PipelineConfig::default()
    };
    let run = run_pipeline(&scene, config)?;
    let (traces, trace_max) = traces(&scene.ir, &flux, &picks)?;

    let score = |masks: &Array3<bool>| {
        let mut s = Scores::default();
        for (m, g) in masks.axis_iter(Axis(0)).zip(scene.cdnet.axis_iter(Axis(0))) {
            s.add(m, g);
        }
        s
    };
    let (fgm, fgr) = (score(&run.motion), score(&run.objects));
    let mot = mot_scores(&scene, &run.summary);

    let out = &args.out;
    let sheet = contact_sheet(&scene, &run, &traces, trace_max);
    write_frames(out, &scene, &run, &sheet)?;
    io::write_text_atomic(&out.join("tracks.txt"), &mot_text(&run.summary))?;
    let names: Vec<OsString> = (0..n).map(|t| frame_name(t).into()).collect();
    io::write_text_atomic(&out.join("events.json"), &events_json(&run.summary, &names))?;

    let report = out.join("report.html");
    let picked: Vec<usize> = traces.iter().map(|(i, _)| *i).collect();
    let html = report::html(&report::Report {
        args,
        config: &flux,
        fgm: &fgm,
        fgr: &fgr,
        mot: &mot,
        summary: &run.summary,
        times: run.times,
        picked: &picked,
        trace_max,
    });
    io::write_text_atomic(&report, &html)?;
    let t = run.times;
    Ok(DemoSummary {
        frames: n,
        size: args.size,
        fgm,
        fgr,
        mot,
        pipeline: t.motion + t.segment + t.track,
        report,
    })
}

/// `k` frame indices evenly spaced over `0..n`, first and last included (all if `n <= k`).
fn pick_frames(n: usize, k: usize) -> Vec<usize> {
    if n <= k {
        return (0..n).collect();
    }
    (0..k)
        .map(|i| (i * (n - 1) + (k - 1) / 2) / (k - 1))
        .collect()
}

/// `trace(J_F)` on a log scale: `255 * ln(1 + trace) / ln(1 + max)`, `max` over the sequence.
fn trace_to_u8(trace: f32, max: f32) -> u8 {
    if max <= 0.0 {
        return 0;
    }
    let v = 255.0 * (trace.max(0.0).ln_1p() / max.ln_1p());
    v.round().clamp(0.0, 255.0) as u8
}

/// One row per picked frame: IR input, trace (log scale), motion mask FGM, object mask FGR,
/// ground truth.
fn contact_sheet(scene: &Scene, run: &PipelineRun, traces: &[Trace], trace_max: f32) -> Array2<u8> {
    let (_, h, w) = scene.ir.dim();
    let g = SHEET_GAP;
    let rows = traces.len();
    let mut sheet = Array2::from_elem(
        (
            rows * h + (rows + 1) * g,
            SHEET_COLUMNS * w + (SHEET_COLUMNS + 1) * g,
        ),
        SHEET_GAP_LEVEL,
    );
    let mask_level = |v: bool| if v { 255u8 } else { 0 };
    for (row, (t, trace)) in traces.iter().enumerate() {
        let y0 = g + row * (h + g);
        for y in 0..h {
            for x in 0..w {
                let cells: [u8; SHEET_COLUMNS] = [
                    scene.ir[[*t, y, x]],
                    trace_to_u8(trace[[y, x]], trace_max),
                    mask_level(run.motion[[*t, y, x]]),
                    mask_level(run.objects[[*t, y, x]]),
                    scene.cdnet[[*t, y, x]],
                ];
                for (c, v) in cells.into_iter().enumerate() {
                    sheet[[y0 + y, g + c * (w + g) + x]] = v;
                }
            }
        }
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn sizes_parse() {
        assert_eq!(
            parse_size("320x240"),
            Ok(Size {
                width: 320,
                height: 240
            })
        );
        assert!(parse_size("96X64").is_ok());
        for bad in ["", "320", "0x10", "10x0", "ax3", "3x-1"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn picks_are_spread() {
        assert_eq!(pick_frames(3, 6), vec![0, 1, 2]);
        assert_eq!(pick_frames(120, 6), vec![0, 24, 48, 71, 95, 119]);
        assert_eq!(pick_frames(1, 6), vec![0]);
    }

    #[test]
    fn scores_count() {
        let m = array![[true, true], [false, false]];
        let g = array![[255u8, 0], [255, 50]];
        let mut s = Scores::default();
        s.add(m.view(), g.view());
        assert_eq!((s.tp, s.fp, s.fn_, s.tn), (1, 1, 1, 1));
        assert_eq!(s.recall(), Some(0.5));
        assert_eq!(s.precision(), Some(0.5));
        assert_eq!(s.f_measure(), Some(0.5));
        assert_eq!(Scores::default().f_measure(), None);
    }

    #[test]
    fn trace_scale() {
        assert_eq!(trace_to_u8(0.0, 100.0), 0);
        assert_eq!(trace_to_u8(100.0, 100.0), 255);
        assert_eq!(trace_to_u8(5.0, 0.0), 0);
        assert!(trace_to_u8(4.0, 100.0) > 50);
    }
}
