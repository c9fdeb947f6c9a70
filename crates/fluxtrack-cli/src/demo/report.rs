//! The demo's HTML report: parameters, mask scores, tracking scores, events, stage times,
//! the contact sheet and a few track overlays.

use std::fmt::Write as _;
use std::time::Duration;

use fluxcore::{EventKind, FluxConfig, StageTimes, TrackingSummary};

use super::{frame_name, pick_frames, DemoArgs, MotScores, Scores, Size, MIN_IOU};

/// Track overlays shown in the report.
const OVERLAY_SHOTS: usize = 4;

/// Everything the report shows.
pub struct Report<'a> {
    /// The demo's options.
    pub args: &'a DemoArgs,
    /// The detector's settings.
    pub config: &'a FluxConfig,
    /// Scores of the motion masks.
    pub fgm: &'a Scores,
    /// Scores of the object masks.
    pub fgr: &'a Scores,
    /// Tracking scores.
    pub mot: &'a MotScores,
    /// Trajectories and events.
    pub summary: &'a TrackingSummary,
    /// Time per stage.
    pub times: StageTimes,
    /// Frames of the contact sheet.
    pub picked: &'a [usize],
    /// Largest trace of the sequence (the contact sheet's scale).
    pub trace_max: f32,
}

fn fmt_score(v: Option<f64>) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.4}"))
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

/// A table with a header row and rows of cells: a label, then numbers (right-aligned).
fn table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut out = String::from("<table>\n<tr>");
    for h in header {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr>\n");
    for row in rows {
        out.push_str("<tr>");
        for (k, cell) in row.iter().enumerate() {
            let class = if k == 0 { "" } else { " class=\"num\"" };
            let _ = write!(out, "<td{class}>{}</td>", escape(cell));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
    out
}

/// A two-column table of names and values.
fn key_values(rows: &[(&str, String)]) -> String {
    let mut out = String::from("<table>\n");
    for (k, v) in rows {
        let _ = writeln!(out, "<tr><th>{}</th><td>{}</td></tr>", escape(k), escape(v));
    }
    out.push_str("</table>\n");
    out
}

fn seconds_and_fps(frames: usize, d: Duration) -> String {
    format!(
        "{:.3} s ({:.1} fps)",
        d.as_secs_f64(),
        frames as f64 / d.as_secs_f64().max(1e-9)
    )
}

fn parameters(r: &Report<'_>) -> String {
    let (args, config) = (r.args, r.config);
    let Size { width, height } = args.size;
    key_values(&[
        ("scene", args.scene.to_string()),
        ("frames", args.frames.to_string()),
        ("size (width x height)", format!("{width} x {height}")),
        ("seed", args.seed.to_string()),
        ("n_ds (spatial filter length)", config.n_ds.to_string()),
        ("n_dt (temporal filter length)", config.n_dt.to_string()),
        (
            "W = n_as (spatial averaging window)",
            config.n_as.to_string(),
        ),
        ("n_at (temporal averaging window)", config.n_at.to_string()),
        ("T (trace threshold)", config.threshold.to_string()),
        ("closing radius", config.closing_radius.to_string()),
        ("fill holes", config.fill_holes.to_string()),
        ("minimum blob area (pixels)", config.min_area.to_string()),
        ("latency (frames)", config.latency().to_string()),
        (
            "segmentation and tracking",
            "paper defaults (fused IR + RGB edges, geodesic active contours, shape split, \
             correspondence-graph tracking)"
                .to_string(),
        ),
    ])
}

fn mask_table(r: &Report<'_>) -> String {
    let row = |name: &str, s: &Scores| {
        vec![
            name.to_string(),
            s.tp.to_string(),
            s.fp.to_string(),
            s.fn_.to_string(),
            fmt_score(s.recall()),
            fmt_score(s.precision()),
            fmt_score(s.f_measure()),
        ]
    };
    table(
        &["mask", "TP", "FP", "FN", "Recall", "Precision", "F-measure"],
        &[
            row("FGM (motion, flux tensor on IR)", r.fgm),
            row("FGR (objects, whole pipeline)", r.fgr),
        ],
    )
}

fn tracking_table(r: &Report<'_>) -> String {
    let m = r.mot;
    table(
        &[
            "tracker",
            "MOTA",
            "MOTP (mean IoU)",
            "ID switches",
            "FP",
            "FN",
            "matches",
            "ground-truth boxes",
            "track boxes",
            "ground-truth objects",
            "tracks (ids)",
            "short tracks dropped",
        ],
        &[vec![
            "whole pipeline (IR + RGB)".to_string(),
            fmt_score(m.mota()),
            fmt_score(m.motp()),
            m.id_switches.to_string(),
            m.fp.to_string(),
            m.fn_.to_string(),
            m.matches.to_string(),
            m.gt_boxes.to_string(),
            m.track_boxes.to_string(),
            m.gt_objects.to_string(),
            m.tracks.to_string(),
            r.summary.pruned.len().to_string(),
        ]],
    )
}

fn events_table(s: &TrackingSummary) -> String {
    let count = |k: EventKind| s.events.iter().filter(|e| e.kind == k).count().to_string();
    table(
        &[
            "tracker",
            "appearances",
            "disappearances",
            "merges",
            "splits",
            "stops",
            "starts",
        ],
        &[vec![
            "whole pipeline (IR + RGB)".to_string(),
            count(EventKind::Appearance),
            count(EventKind::Disappearance),
            count(EventKind::Merge),
            count(EventKind::Split),
            count(EventKind::Stop),
            count(EventKind::Start),
        ]],
    )
}

fn events_list(s: &TrackingSummary) -> String {
    let shown: Vec<String> = s
        .events
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                EventKind::Merge | EventKind::Split | EventKind::Stop | EventKind::Start
            )
        })
        .map(|e| {
            let ids: Vec<String> = e.ids.iter().map(u64::to_string).collect();
            format!(
                "{} of {} at frame {}",
                e.kind.as_str(),
                ids.join("+"),
                e.frame
            )
        })
        .collect();
    if shown.is_empty() {
        "none".to_string()
    } else {
        shown.join(", ")
    }
}

fn times_table(r: &Report<'_>) -> String {
    let n = r.args.frames;
    let t = r.times;
    table(
        &["stage", "time"],
        &[
            vec!["motion".into(), seconds_and_fps(n, t.motion)],
            vec!["segmentation".into(), seconds_and_fps(n, t.segment)],
            vec!["tracking".into(), seconds_and_fps(n, t.track)],
            vec![
                "all".into(),
                seconds_and_fps(n, t.motion + t.segment + t.track),
            ],
        ],
    )
}

/// The report page.
pub fn html(r: &Report<'_>) -> String {
    let args = r.args;
    let picked: Vec<String> = r.picked.iter().map(|i| i.to_string()).collect();
    let shots: String = pick_frames(args.frames, OVERLAY_SHOTS)
        .into_iter()
        .map(|t| {
            format!(
                "<img src=\"overlays/{}\" alt=\"track overlay of frame {t}\" style=\"width:49%\">\n",
                frame_name(t)
            )
        })
        .collect();
    format!(
        r#"<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>fluxtrack demo: {scene}</title>
<style>
body {{ font-family: sans-serif; max-width: 60em; margin: 2em auto; padding: 0 1em; }}
table {{ border-collapse: collapse; margin: 1em 0; }}
th, td {{ border: 1px solid #aaa; padding: 0.25em 0.75em; text-align: left; }}
td.num {{ text-align: right; font-family: monospace; }}
img {{ max-width: 100%; image-rendering: pixelated; }}
</style>
</head>
<body>
<h1>fluxtrack demo: the whole system on scene <code>{scene}</code></h1>
<p>{frames} frames of {width}x{height} of the generated registered IR + RGB scene
<code>{scene}</code> (<code>fluxsynth</code>): {description}. The pipeline runs flux
tensor motion detection on IR (FGM), refines the motion blobs by geodesic active contours
on the fused IR + RGB edges and splits them by shape (FGR), and tracks the objects.
MOG2 baselines are in the Python demo (<code>python -m fluxpy demo</code>), since OpenCV
is not a dependency of this tool.</p>
<h2>Parameters</h2>
{parameters}<h2>Mask scores against ground truth</h2>
<p>Pixel counts over all {frames} frames, CDnet rules: 255 object positive, 0 background
and 50 cast shadow negative, the 170 boundary band not scored.</p>
{masks}<h2>Tracking scores against ground truth</h2>
<p>CLEAR MOT over all frames against the scene's boxes of every visible object (occluded
ones included): a match needs IoU &ge; {min_iou}; matches of the previous frame are kept
while their IoU stays above that, the other boxes are matched greedily by IoU (highest
first, not Hungarian). MOTA = 1 &minus; (FN + FP + ID switches) / ground-truth boxes;
MOTP is the mean IoU of the matches. Tracks: <a href="tracks.txt">tracks.txt</a>
(MOTChallenge, 1-based frames).</p>
{tracking}<h2>Events</h2>
<p>Merges and splits (0-based frames, as the file names): {events}. All events: <a href="events.json">events.json</a>.</p>
{event_counts}<h2>Stage times</h2>
{times}<h2>Contact sheet</h2>
<p>Rows: frames {picked}. Columns: IR input; trace(J<sub>F</sub>) on a log scale,
255&middot;ln(1&nbsp;+&nbsp;trace)&nbsp;/&nbsp;ln(1&nbsp;+&nbsp;{trace_max:.1}), the largest
trace of the sequence; motion mask FGM; object mask FGR; ground truth (CDnet codes: 255
object, 170 boundary, 50 cast shadow).</p>
<p><img src="contact_sheet.png" alt="contact sheet: input, trace, FGM, FGR and ground truth of frames {picked}"></p>
<h2>Track overlays</h2>
<p>Contours, ids and trails over the colour frame.</p>
{shots}<p>All frames: <code>ir/</code>, <code>rgb/</code> (inputs), <code>motion/</code>
(FGM), <code>masks/</code> (FGR), <code>overlays/</code>, <code>gt_masks/</code> (ground
truth, CDnet codes), named <code>NNNNNN.png</code> from 000000, masks 0/255.</p>
</body>
</html>
"#,
        scene = args.scene,
        description = escape(args.scene.description()),
        frames = args.frames,
        width = args.size.width,
        height = args.size.height,
        parameters = parameters(r),
        masks = mask_table(r),
        min_iou = MIN_IOU,
        tracking = tracking_table(r),
        events = escape(&events_list(r.summary)),
        event_counts = events_table(r.summary),
        times = times_table(r),
        picked = picked.join(", "),
        trace_max = r.trace_max,
    )
}
