//! `fluxtrack demo`: the detector on the IR channel of a generated scene with ground truth
//! (default "crossing"), with a contact sheet and an HTML report of the mask scores.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use clap::Args;
use fluxcore::{FluxConfig, FluxFrameRef, FluxTensor, FrameView};
use fluxsynth as synth;
use ndarray::{Array2, Array3, ArrayView2, Axis};
use rayon::prelude::*;

use crate::config::FluxArgs;
use crate::error::{CliError, Result};
use crate::io::{self, Staging};

/// Frames shown in the contact sheet (fewer when the sequence is shorter).
const SHEET_ROWS: usize = 6;
/// Gap between the contact sheet's cells, in pixels, and its grey level.
const SHEET_GAP: usize = 4;
const SHEET_GAP_LEVEL: u8 = 96;
/// Largest sequence the demo generates (frames x height x width).
const MAX_PIXELS: usize = 1 << 30;

/// Options of `fluxtrack demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Output folder (created if needed): ir/, motion/ and gt_masks/ (NNNNNN.png from
    /// 000000), contact_sheet.png and report.html
    #[arg(long, short, value_name = "DIR", default_value = "fluxtrack_demo")]
    pub out: PathBuf,
    /// Number of frames to generate
    /// Generated scene (crossing, side_by_side, shadows, camouflage, traffic).
    #[arg(long, value_name = "NAME", default_value = "crossing", value_parser = parse_scene)]
    pub scene: synth::SceneName,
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

/// A frame size.
/// Parses a scene name of `fluxsynth` (the error lists the valid names).
pub fn parse_scene(s: &str) -> std::result::Result<synth::SceneName, String> {
    s.parse()
        .map_err(|e| crate::synth::synth_error(e).to_string())
}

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

fn fmt_score(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.4}"))
}

/// What `fluxtrack demo` produced.
#[derive(Debug, Clone)]
pub struct DemoSummary {
    /// Frames generated.
    pub frames: usize,
    /// Frame size.
    pub size: Size,
    /// Scores over all frames.
    pub scores: Scores,
    /// Time spent inside the detector.
    pub detector: Duration,
    /// The HTML report.
    pub report: PathBuf,
}

/// Runs `fluxtrack demo`.
pub fn run(args: &DemoArgs) -> Result<DemoSummary> {
    let config = args.flux.resolve()?;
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
    let scene =
        synth::scene(args.scene, n, height, width, args.seed).map_err(crate::synth::synth_error)?;
    let (video, truth) = (scene.ir, scene.cdnet);
    let picks = pick_frames(n, SHEET_ROWS);

    // Detect, keeping every mask and the traces of the contact sheet's frames.
    let mut ft = FluxTensor::new(config.clone())?;
    let mut masks = Array3::<bool>::from_elem((n, height, width), false);
    let mut traces: Vec<(usize, Array2<f32>)> = Vec::with_capacity(picks.len());
    let mut trace_max = 0f32;
    let mut store = |r: FluxFrameRef<'_>| {
        let i = r.index as usize;
        if i < n {
            masks.index_axis_mut(Axis(0), i).assign(&r.mask);
        }
        trace_max = r.trace.iter().fold(trace_max, |m, &v| m.max(v));
        if picks.contains(&i) {
            traces.push((i, r.trace.to_owned()));
        }
    };
    let t0 = Instant::now();
    for frame in video.axis_iter(Axis(0)) {
        if let Some(r) = ft.push(FrameView::U8(frame))? {
            store(r);
        }
    }
    ft.flush_each(&mut store);
    let detector = t0.elapsed();

    let mut scores = Scores::default();
    for (m, g) in masks.axis_iter(Axis(0)).zip(truth.axis_iter(Axis(0))) {
        scores.add(m, g);
    }

    // Frames, masks and ground truth, each in a folder that appears only when complete.
    let out = &args.out;
    let dirs = [
        Staging::create(out, "ir")?,
        Staging::create(out, "motion")?,
        Staging::create(out, "gt_masks")?,
    ];
    let to_bytes = |m: ArrayView2<'_, bool>| -> Vec<u8> {
        m.iter().map(|&v| if v { 255 } else { 0 }).collect()
    };
    (0..n).into_par_iter().try_for_each(|t| -> Result<()> {
        let name = format!("{t:06}.png");
        let frame: Vec<u8> = video.index_axis(Axis(0), t).iter().copied().collect();
        io::write_gray8(&dirs[0].path().join(&name), width, height, &frame)?;
        let mask = to_bytes(masks.index_axis(Axis(0), t));
        io::write_gray8(&dirs[1].path().join(&name), width, height, &mask)?;
        let gt: Vec<u8> = truth.index_axis(Axis(0), t).iter().copied().collect();
        io::write_gray8(&dirs[2].path().join(&name), width, height, &gt)?;
        Ok(())
    })?;

    traces.sort_by_key(|(i, _)| *i);
    let sheet = contact_sheet(&video, &masks, &truth, &traces, trace_max);
    let (sheet_w, sheet_h) = (sheet.ncols(), sheet.nrows());
    let sheet_pixels: Vec<u8> = sheet.iter().copied().collect();
    io::write_gray8_atomic(
        &out.join("contact_sheet.png"),
        sheet_w,
        sheet_h,
        &sheet_pixels,
    )?;
    for dir in dirs {
        dir.commit()?;
    }

    let report = out.join("report.html");
    let picked: Vec<usize> = traces.iter().map(|(i, _)| *i).collect();
    let html = report_html(args, &config, &scores, &picked, trace_max, detector);
    io::write_text_atomic(&report, &html)?;
    Ok(DemoSummary {
        frames: n,
        size: args.size,
        scores,
        detector,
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

/// One row per picked frame: input, trace (log scale), motion mask, ground truth.
fn contact_sheet(
    video: &Array3<u8>,
    masks: &Array3<bool>,
    truth: &Array3<u8>,
    traces: &[(usize, Array2<f32>)],
    trace_max: f32,
) -> Array2<u8> {
    let (_, h, w) = video.dim();
    let g = SHEET_GAP;
    let cols = 4;
    let rows = traces.len();
    let mut sheet = Array2::from_elem(
        (rows * h + (rows + 1) * g, cols * w + (cols + 1) * g),
        SHEET_GAP_LEVEL,
    );
    let mask_level = |v: bool| if v { 255u8 } else { 0 };
    for (row, (t, trace)) in traces.iter().enumerate() {
        let y0 = g + row * (h + g);
        for y in 0..h {
            for x in 0..w {
                let cells = [
                    video[[*t, y, x]],
                    trace_to_u8(trace[[y, x]], trace_max),
                    mask_level(masks[[*t, y, x]]),
                    truth[[*t, y, x]],
                ];
                for (c, v) in cells.into_iter().enumerate() {
                    sheet[[y0 + y, g + c * (w + g) + x]] = v;
                }
            }
        }
    }
    sheet
}

/// Escapes text for HTML.
fn escape(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            '&' => "&amp;".to_string(),
            '<' => "&lt;".to_string(),
            '>' => "&gt;".to_string(),
            '"' => "&quot;".to_string(),
            c => c.to_string(),
        })
        .collect()
}

fn report_html(
    args: &DemoArgs,
    config: &FluxConfig,
    scores: &Scores,
    picked: &[usize],
    trace_max: f32,
    detector: Duration,
) -> String {
    let Size { width, height } = args.size;
    let mut rows = String::new();
    let mut row = |k: &str, v: String| {
        let _ = writeln!(
            rows,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(k),
            escape(&v)
        );
    };
    row("frames", args.frames.to_string());
    row("size (width x height)", format!("{width} x {height}"));
    row("seed", args.seed.to_string());
    row("n_ds (spatial filter length)", config.n_ds.to_string());
    row("n_dt (temporal filter length)", config.n_dt.to_string());
    row(
        "W = n_as (spatial averaging window)",
        config.n_as.to_string(),
    );
    row("n_at (temporal averaging window)", config.n_at.to_string());
    row("T (trace threshold)", config.threshold.to_string());
    row("closing radius", config.closing_radius.to_string());
    row("fill holes", config.fill_holes.to_string());
    row("minimum blob area (pixels)", config.min_area.to_string());
    row("latency (frames)", config.latency().to_string());
    row(
        "detector time",
        format!(
            "{:.3} s ({:.1} fps)",
            detector.as_secs_f64(),
            args.frames as f64 / detector.as_secs_f64().max(1e-9)
        ),
    );
    let picked: Vec<String> = picked.iter().map(|i| i.to_string()).collect();
    format!(
        r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>fluxtrack demo</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; padding: 0 1em; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
th, td {{ border: 1px solid #aaa; padding: 0.25em 0.75em; text-align: left; }}
td.num {{ text-align: right; font-family: monospace; }}
img {{ max-width: 100%; image-rendering: pixelated; }}
</style>
</head>
<body>
<h1>fluxtrack demo: flux tensor motion detection</h1>
<p>The IR channel of the generated registered IR + RGB scene <code>{scene}</code>
(<code>fluxsynth</code>): {description}. Scored against the ground truth with the
CDnet rules: 255 object, 0 background and 50 cast shadow negative, the 170 boundary band
not scored. MOG2 baselines on RGB and IR are in the Python demo
(<code>python -m fluxpy demo</code>), since OpenCV is not a dependency of this tool.</p>
<h2>Parameters</h2>
<table>
{rows}</table>
<h2>Mask scores against ground truth</h2>
<p>Pixel counts over all {frames} frames.</p>
<table>
<tr><th>TP</th><th>FP</th><th>FN</th><th>Recall</th><th>Precision</th><th>F-measure</th></tr>
<tr><td class="num">{tp}</td><td class="num">{fp}</td><td class="num">{fn_}</td><td class="num">{recall}</td><td class="num">{precision}</td><td class="num">{f}</td></tr>
</table>
<h2>Contact sheet</h2>
<p>Rows: frames {picked}. Columns: input; trace(J<sub>F</sub>) on a log scale,
255&middot;ln(1&nbsp;+&nbsp;trace)&nbsp;/&nbsp;ln(1&nbsp;+&nbsp;{trace_max:.1}), the largest
trace of the sequence; motion mask; ground truth (CDnet codes: 255 object, 170 boundary,
50 cast shadow).</p>
<p><img src="contact_sheet.png" alt="contact sheet: input, trace, motion mask and ground truth of frames {picked}"></p>
<p>All frames: <code>ir/</code> (input), <code>motion/</code> (motion masks),
<code>gt_masks/</code> (ground truth, CDnet codes), named <code>NNNNNN.png</code> from
000000, motion masks 0/255.</p>
</body>
</html>
"#,
        frames = args.frames,
        tp = scores.tp,
        fp = scores.fp,
        fn_ = scores.fn_,
        recall = fmt_score(scores.recall()),
        precision = fmt_score(scores.precision()),
        f = fmt_score(scores.f_measure()),
        picked = picked.join(", "),
        scene = args.scene,
        description = escape(args.scene.description()),
    )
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
