//! `fluxtrack track`: the whole pipeline over folders or video files of registered IR
//! (+ RGB) frames.
//!
//! Every check that can fail on the inputs (folders, counts, sizes, depths) runs before the
//! first frame is processed. Output folders are staged and appear only when complete;
//! `tracks.txt` and `events.json` are written last, each atomically, so an error leaves no
//! half-written result. With `--no-history` (bounded memory for endless inputs) the two
//! files are streamed into their staged copies as trajectories become final, and are still
//! published only at the end.

use std::collections::{HashMap, VecDeque};
use std::ffi::OsString;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::Args;
use fluxcore::{
    ColorView, FrameOutput, MotionSource, ObjectScale, OwnedFrameOutput, Pipeline, Preset,
    Threshold, TrackingSummary,
};
use ndarray::{Array3, ArrayView2, ArrayView3};
use rayon::prelude::*;

use crate::config::pipeline_config;
use crate::error::{CliError, Result};
use crate::io::{self, Frame, Staging};
use crate::overlap;
use crate::video::{self, FrameBuf, Input, VideoReader, VideoWriter};

/// Centroids kept per object for the trails of the overlays.
const TRAIL: usize = 40;

/// Options of `fluxtrack track`.
#[derive(Args, Debug, Clone)]
pub struct TrackArgs {
    /// Folder of IR frames (any image format `motion` reads; 8- or 16-bit, colour is
    /// converted to grey), in natural order of their names; or a video file (mp4, mkv,
    /// avi, mov ..., read with FFmpeg; grey formats of more than 8 bits as 16-bit)
    #[arg(long, value_name = "DIR|VIDEO")]
    pub ir: PathBuf,
    /// Folder or video file of the registered colour frames, paired with the IR frames in
    /// order (same count, and the same size as the IR frames unless --homography is given;
    /// read as 8-bit RGB)
    #[arg(long, value_name = "DIR|VIDEO")]
    pub rgb: Option<PathBuf>,
    /// Frame rate of the input: the tracker's time-like settings (durations in frames,
    /// speeds, the Kalman filter's acceleration, the background rates), given for 30 fps,
    /// are scaled to it; also the rate of --overlay-video. Default: a video's own rate, 30
    /// for folders
    #[arg(long, value_name = "FPS")]
    pub fps: Option<f64>,
    /// Also write the overlays (as --overlays draws them) as an H.264 video (.mp4, .mkv,
    /// .mov or .avi), encoded by ffmpeg while tracking, at the input's frame rate; it
    /// appears only once complete
    #[arg(long, value_name = "FILE.mp4")]
    pub overlay_video: Option<PathBuf>,
    /// Output folder: masks/ (FGR, 0/255), motion/ (FGM, 0/255), tracks.txt
    /// (MOTChallenge), events.json, and overlays/ with --overlays (or those --outputs names)
    #[arg(long, short, value_name = "OUT")]
    pub out: PathBuf,
    /// TOML file with [flux], [motion], [segment.edges], [segment.contour],
    /// [segment.split], [segment.stage] and [track] tables and optional top-level `preset`,
    /// `object_scale` and `homography` (as fluxpy's Tracker.config_toml writes); missing keys
    /// keep the preset's values
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Starting point of the settings: `default`, or `paper` for exactly the paper's system
    /// (IR-only motion, T = 4); replaces the config file's preset [default: default]
    #[arg(long, value_name = "NAME")]
    pub preset: Option<Preset>,
    /// Motion threshold T on trace(J_F): `auto` (from the sensor's noise) or a fixed number
    /// in squared input units; overrides the preset and the config file [default: auto]
    #[arg(long, value_name = "auto|T")]
    pub threshold: Option<Threshold>,
    /// Where the motion mask comes from: `ir`, `rgb` (the colour frames, shadows and light
    /// changes left out) or `fused` (IR joined by what the colour frames see move);
    /// overrides the preset and the config file [default: fused; paper preset: ir]
    #[arg(long, value_name = "ir|rgb|fused")]
    pub motion: Option<MotionSource>,
    /// How large objects are against the defaults' 320x240 scale: `auto` (from the frame
    /// size, sqrt(W H / (320 x 240))) or a factor; the object-sized settings (least areas,
    /// the edges' smoothing) follow it. Overrides the preset and the config file
    /// [default: auto; paper preset: 1]
    #[arg(long, value_name = "auto|S")]
    pub object_scale: Option<ObjectScale>,
    /// Homography from RGB to IR pixel coordinates (three lines of three numbers, as
    /// `fluxtrack register` writes): the colour frames are warped onto the IR grid before
    /// fusion, so they may have another size and field of view
    #[arg(long, value_name = "H.txt")]
    pub homography: Option<PathBuf>,
    /// Region of interest: an image of the IR frames' size whose nonzero pixels are
    /// watched (CDnet's ROI.bmp); nothing outside it becomes an object, and what moves
    /// there does not change the motion inside
    #[arg(long, value_name = "MASK.png")]
    pub roi: Option<PathBuf>,
    /// Worker threads (0 = one per core)
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Also write overlays/<ir stem>.png: contours, ids and trails over the colour frame
    /// (over the IR frame without --rgb), like the paper's Fig. 11
    #[arg(long)]
    pub overlays: bool,
    /// The results to write, comma-separated: tracks (tracks.txt), events (events.json),
    /// masks (masks/), motion (motion/), overlays (overlays/, as --overlays). Results left
    /// out are not written, and an earlier run's copies of them in OUT stay as they are
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        num_args = 1..,
        default_value = "tracks,events,masks,motion"
    )]
    pub outputs: Vec<OutputKind>,
    /// Bounded memory for endless inputs: each trajectory is revised and filtered as soon
    /// as nothing can change it any more, written out and forgotten. tracks.txt and
    /// events.json are then streamed (rows in the order trajectories end, each one's in
    /// frame order; events in the order they become final) into staged files that are
    /// still published only when the run completes. Without it everything is kept until
    /// the end and both files are sorted by frame
    #[arg(long)]
    pub no_history: bool,
}

/// What a run did, for the summary.
#[derive(Debug, Clone)]
pub struct TrackSummary {
    /// Frames processed.
    pub frames: usize,
    /// Wall time, reading and writing included.
    pub wall: Duration,
    /// Time per stage: motion, segmentation, tracking.
    pub stages: [Duration; 3],
    /// Time spent reading and writing, beside the pipeline.
    pub io: TimeSpent,
    /// Objects kept after the segment filter.
    pub objects: usize,
    /// Ids dropped by the segment filter.
    pub pruned: usize,
    /// Events by kind: appearance, disappearance, merge, split, stop, start.
    pub events: EventCounts,
    /// The motion threshold: how it was set, and the range of T and of the noise estimate
    /// over the frames.
    pub motion: MotionRange,
    /// The contours' work over the frames.
    pub contours: ContourTally,
    /// The output folder.
    pub out: PathBuf,
    /// The frame rate the settings were scaled to, and where it came from.
    pub rate: (f64, &'static str),
    /// The object scale the settings were scaled to, and where it came from.
    pub object_scale: (f64, String),
}

/// Where the time of a run went beside the pipeline: reading and writing run on threads of
/// their own, overlapped with the pipeline, which waits only when they fall behind.
#[derive(Debug, Clone, Copy)]
pub struct TimeSpent {
    /// Decoding the image folders, on their reading threads (`None` for a video: the ffmpeg
    /// process decodes it).
    pub read: Option<Duration>,
    /// Time the pipeline waited for input frames.
    pub read_wait: Duration,
    /// Encoding, writing and syncing the result images (and the overlay video's frames),
    /// on the writing threads, and the time the pipeline waited for them.
    pub write: overlap::WriteTimes,
    /// Writing `tracks.txt` and `events.json`, syncing everything to the disk and
    /// publishing it, after the last frame.
    pub publish: Duration,
}

impl std::fmt::Display for TimeSpent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = |d: Duration| d.as_secs_f64();
        match self.read {
            Some(r) => write!(f, "reading {:.2} s", s(r))?,
            None => write!(f, "reading by ffmpeg")?,
        }
        write!(
            f,
            " (the pipeline waited {:.2} s), writing {:.2} s and syncing {:.2} s (waited \
             {:.2} s), publishing {:.2} s",
            s(self.read_wait),
            s(self.write.write),
            s(self.write.sync),
            s(self.write.waited),
            s(self.publish)
        )
    }
}

/// The range of the detector's threshold and noise estimate over a run.
#[derive(Debug, Clone, Copy)]
pub struct MotionRange {
    /// The configured threshold.
    pub mode: Threshold,
    /// Least and largest `T`.
    pub threshold: (f32, f32),
    /// Least and largest noise estimate.
    pub noise_sigma: (f32, f32),
}

impl MotionRange {
    fn new(mode: Threshold) -> Self {
        MotionRange {
            mode,
            threshold: (f32::INFINITY, f32::NEG_INFINITY),
            noise_sigma: (f32::INFINITY, f32::NEG_INFINITY),
        }
    }

    fn add(&mut self, s: fluxcore::MotionStats) {
        let widen = |r: &mut (f32, f32), v: f32| *r = (r.0.min(v), r.1.max(v));
        widen(&mut self.threshold, s.threshold);
        widen(&mut self.noise_sigma, s.noise_sigma);
    }
}

impl std::fmt::Display for MotionRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let range = |(a, b): (f32, f32)| {
            if a > b {
                "-".to_string()
            } else if (b - a) <= 0.005 * b.abs() {
                format!("{a:.3}")
            } else {
                format!("{a:.3}..{b:.3}")
            }
        };
        write!(
            f,
            "motion threshold {}: T = {}, sensor noise sigma = {}",
            self.mode,
            range(self.threshold),
            range(self.noise_sigma)
        )
    }
}

/// The active contours' work over a run: how many blobs, how many iterations, how many
/// started from the tracked objects' predictions.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContourTally {
    /// Motion blobs segmented.
    pub blobs: usize,
    /// Contour iterations, summed over the blobs.
    pub iterations: usize,
    /// Blobs whose contour started from the predictions (warm start).
    pub warm_starts: usize,
    /// Warm-started blobs evolved again from their boundary.
    pub warm_fallbacks: usize,
}

impl ContourTally {
    fn add(&mut self, s: fluxcore::SegmentStats) {
        self.blobs += s.blobs;
        self.iterations += s.iterations;
        self.warm_starts += s.warm_starts;
        self.warm_fallbacks += s.warm_fallbacks;
    }
}

impl std::fmt::Display for ContourTally {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let per = |a: usize| a as f64 / self.blobs.max(1) as f64;
        write!(
            f,
            "contours: {} blobs, {:.1} iterations per blob; {:.0}% started from the tracked objects' predictions, {} of them evolved again from the blob",
            self.blobs,
            per(self.iterations),
            100.0 * per(self.warm_starts + self.warm_fallbacks),
            self.warm_fallbacks
        )
    }
}

impl std::fmt::Display for TrackSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let fps = |d: Duration| io::fps(self.frames, d);
        let pipeline: Duration = self.stages.iter().sum();
        writeln!(
            f,
            "{} frames in {:.2} s: {:.1} fps overall, {:.1} fps pipeline (motion {:.0}, \
             segmentation {:.0}, tracking {:.0} fps)",
            self.frames,
            self.wall.as_secs_f64(),
            fps(self.wall),
            fps(pipeline),
            fps(self.stages[0]),
            fps(self.stages[1]),
            fps(self.stages[2]),
        )?;
        writeln!(f, "time beside the pipeline: {}", self.io)?;
        writeln!(f, "{}", self.motion)?;
        writeln!(f, "{}", self.contours)?;
        writeln!(f, "frame rate {} fps ({})", self.rate.0, self.rate.1)?;
        writeln!(
            f,
            "object scale {:.2} ({})",
            self.object_scale.0, self.object_scale.1
        )?;
        let [a, d, m, s, stop, start] = self.events;
        write!(
            f,
            "{} objects ({} short tracks dropped); events: {a} appearances, {d} \
             disappearances, {m} merges, {s} splits, {stop} stops, {start} starts; results in {}",
            self.objects,
            self.pruned,
            self.out.display()
        )
    }
}

/// The results `track` writes (`--outputs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputKind {
    /// `tracks.txt`: the trajectories, MOTChallenge rows.
    Tracks,
    /// `events.json`: appearances, disappearances, merges, splits, stops and starts.
    Events,
    /// `masks/`: the objects' masks FGR, 0/255 PNGs.
    Masks,
    /// `motion/`: the motion masks FGM, 0/255 PNGs.
    Motion,
    /// `overlays/`: contours, ids and trails over the colour frames (as `--overlays`).
    Overlays,
}

/// Which results a run writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Wanted {
    tracks: bool,
    events: bool,
    masks: bool,
    motion: bool,
    overlays: bool,
}

impl Wanted {
    fn of(args: &TrackArgs) -> Self {
        let has = |k| args.outputs.contains(&k);
        Wanted {
            tracks: has(OutputKind::Tracks),
            events: has(OutputKind::Events),
            masks: has(OutputKind::Masks),
            motion: has(OutputKind::Motion),
            overlays: has(OutputKind::Overlays) || args.overlays,
        }
    }
}

/// Output folders being written, and the thread that writes them.
struct Outputs {
    /// First, so that it is dropped (and waited for) before the staging folders are removed.
    writer: overlap::Writer,
    masks: Option<Staging>,
    motion: Option<Staging>,
    overlays: Option<Staging>,
    /// Whether overlays are drawn (for `overlays/` or the overlay video).
    draw: bool,
    names: Vec<OsString>,
    trails: Trails,
}

impl Outputs {
    fn png(&self, stage: Option<&Staging>, index: u64) -> Result<Option<PathBuf>> {
        let Some(stage) = stage else {
            return Ok(None);
        };
        let name = self
            .names
            .get(index as usize)
            .ok_or_else(|| CliError::Internal(format!("result for unknown frame {index}")))?;
        Ok(Some(stage.path().join(name)))
    }

    /// Queues the frame's images for the writing thread.
    fn write(&mut self, f: &FrameOutput<'_>, background: &Array3<u8>) -> Result<()> {
        let (w, h) = self.writer.size();
        let mut job = overlap::WriteJob::default();
        if let Some(path) = self.png(self.masks.as_ref(), f.index)? {
            let mut px = self.writer.buffer(w * h);
            io::extend_mask_bytes(&mut px, f.regions, |l| l != 0);
            job.masks = Some((path, px));
        }
        if let Some(path) = self.png(self.motion.as_ref(), f.index)? {
            let mut px = self.writer.buffer(w * h);
            io::extend_mask_bytes(&mut px, f.motion, |m| m);
            job.motion = Some((path, px));
        }
        if self.draw {
            extend_trails(&mut self.trails, f.objects);
            let path = self.png(self.overlays.as_ref(), f.index)?;
            let px = draw_overlay(background.view(), f.ids, f.objects, &self.trails);
            job.overlay = Some((path, px));
        }
        self.writer.send(job)
    }
}

impl Outputs {
    /// With `--no-history`: forgets the trails of the objects handed out and out of view.
    fn forget_trails(&mut self, f: &FrameOutput<'_>) {
        let e = f.ended;
        for id in e
            .trajectories
            .iter()
            .map(|t| t.id)
            .chain(e.pruned.iter().copied())
        {
            if !f.objects.iter().any(|o| o.id == id) {
                self.trails.remove(&id);
            }
        }
    }
}

/// Past centroids of each object, for the trails of the overlays.
pub(crate) type Trails = HashMap<u64, VecDeque<(f64, f64)>>;

/// Appends this frame's centroids to the trails, keeping the last [`TRAIL`] of each.
pub(crate) fn extend_trails(trails: &mut Trails, objects: &[fluxcore::TrackedObject]) {
    for o in objects {
        let trail = trails.entry(o.id).or_default();
        trail.push_back(o.centroid);
        if trail.len() > TRAIL {
            trail.pop_front();
        }
    }
}

/// A colour for an id (distinct hues, bright enough over dark IR).
fn id_color(id: u64) -> [u8; 3] {
    let hue = (id as f64 * 0.618_033_988_75).fract() * 6.0;
    let x = 1.0 - (hue % 2.0 - 1.0).abs();
    let (r, g, b) = match hue as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [r, g, b].map(|v: f64| (55.0 + 200.0 * v) as u8)
}

/// 3x5 digits, one row of 3 bits per entry (top row first).
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

fn put(px: &mut [u8], w: usize, h: usize, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
        let i = 3 * (y as usize * w + x as usize);
        px[i..i + 3].copy_from_slice(&c);
    }
}

/// Contours (pixels whose 4-neighbour has another id), the id above each box, and the trail
/// of past centroids, over the background frame (`height x width x 3`); RGB, row-major.
pub(crate) fn draw_overlay(
    background: ArrayView3<'_, u8>,
    ids: ArrayView2<'_, u32>,
    objects: &[fluxcore::TrackedObject],
    trails: &Trails,
) -> Vec<u8> {
    let (h, w) = ids.dim();
    let mut px: Vec<u8> = background.iter().copied().collect();
    for y in 0..h {
        for x in 0..w {
            let l = ids[(y, x)];
            if l == 0 {
                continue;
            }
            let edge = (x == 0 || ids[(y, x - 1)] != l)
                || (x + 1 == w || ids[(y, x + 1)] != l)
                || (y == 0 || ids[(y - 1, x)] != l)
                || (y + 1 == h || ids[(y + 1, x)] != l);
            if edge {
                put(&mut px, w, h, x as i64, y as i64, id_color(u64::from(l)));
            }
        }
    }
    for o in objects {
        let c = id_color(o.id);
        if let Some(trail) = trails.get(&o.id) {
            for &(x, y) in trail {
                put(&mut px, w, h, x.round() as i64, y.round() as i64, c);
            }
        }
        // The id, 1 px above the box (inside it when the box touches the top).
        let text = o.id.to_string();
        let y0 = if o.bbox.y0 >= 7 {
            o.bbox.y0 as i64 - 7
        } else {
            o.bbox.y1 as i64 + 1
        };
        for (k, ch) in text.bytes().enumerate() {
            let d = DIGITS[(ch - b'0') as usize];
            for (row, bits) in d.iter().enumerate() {
                for col in 0..3 {
                    if bits >> (2 - col) & 1 == 1 {
                        let x = o.bbox.x0 as i64 + 4 * k as i64 + col;
                        put(&mut px, w, h, x, y0 + row as i64, c);
                    }
                }
            }
        }
    }
    px
}

fn grey_to_rgb(f: &Frame) -> Array3<u8> {
    match f {
        Frame::U8(a) => {
            let (h, w) = a.dim();
            Array3::from_shape_fn((h, w, 3), |(y, x, _)| a[(y, x)])
        }
        Frame::U16(a) => {
            let (h, w) = a.dim();
            Array3::from_shape_fn((h, w, 3), |(y, x, _)| (a[(y, x)] >> 8) as u8)
        }
        // Not produced by `io::decode`; grey levels in 8-bit units, saturated.
        Frame::F32(a) => {
            let (h, w) = a.dim();
            Array3::from_shape_fn((h, w, 3), |(y, x, _)| a[(y, x)].clamp(0.0, 255.0) as u8)
        }
    }
}

/// A colour frame warped onto the IR grid, for the overlays.
fn warped_background(
    h: &fluxcore::Homography,
    rgb: &Array3<u8>,
    ir_dim: (usize, usize),
) -> Result<Array3<u8>> {
    let mut out = None;
    fluxcore::register::warp_rgb_into(h, ColorView::U8(rgb.view()), ir_dim, &mut out)?;
    match out {
        Some(fluxcore::OwnedColor::U8(a)) => Ok(a),
        _ => Err(CliError::Internal("warped overlay background".into())),
    }
}

/// The colour frame the next result's overlay is drawn on (results come `latency` frames
/// after their input, in order); an empty one when no overlays are drawn.
fn next_background(backgrounds: &mut VecDeque<Array3<u8>>, overlays: bool) -> Array3<u8> {
    if overlays {
        backgrounds
            .pop_front()
            .unwrap_or_else(|| Array3::zeros((1, 1, 3)))
    } else {
        Array3::zeros((0, 0, 3))
    }
}

fn json_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The events as a JSON array, each with its frame (1-based, as in `tracks.txt`), the name
/// of its image (`names[frame - 1]` without `.png`), kind and ids.
pub(crate) fn events_json(s: &TrackingSummary, names: &[OsString]) -> String {
    let mut out = String::from("[\n");
    for (k, e) in s.events.iter().enumerate() {
        out.push_str(&event_line(e, names));
        out.push_str(if k + 1 < s.events.len() { ",\n" } else { "\n" });
    }
    out.push_str("]\n");
    out
}

/// One event of [`events_json`], without the comma and newline after it.
fn event_line(e: &fluxcore::Event, names: &[OsString]) -> String {
    let image = names
        .get(e.frame as usize)
        .map(|n| {
            let n = n.to_string_lossy();
            n.strip_suffix(".png").unwrap_or(&n).to_string()
        })
        .unwrap_or_default();
    let ids: Vec<String> = e.ids.iter().map(u64::to_string).collect();
    format!(
        "  {{\"frame\": {}, \"image\": {}, \"kind\": \"{}\", \"ids\": [{}]}}",
        e.frame + 1,
        json_string(&image),
        e.kind.as_str(),
        ids.join(", "),
    )
}

/// The trajectories as MOTChallenge rows (1-based frames), by frame then id.
pub(crate) fn mot_text(s: &TrackingSummary) -> String {
    let mut rows: Vec<(u64, u64, [usize; 4])> = Vec::new();
    for t in &s.trajectories {
        for o in &t.observations {
            let b = o.object.bbox;
            rows.push((o.frame, t.id, [b.x0, b.y0, b.width(), b.height()]));
        }
    }
    rows.sort_unstable();
    let mut out = String::new();
    for (frame, id, [x, y, w, h]) in rows {
        let _ = writeln!(out, "{},{id},{x},{y},{w},{h},1,-1,-1", frame + 1);
    }
    out
}

/// Events by kind, indexed by `EventKind as usize` (`Start` is the last kind).
pub type EventCounts = [usize; fluxcore::EventKind::Start as usize + 1];

fn count_events(counts: &mut EventCounts, events: &[fluxcore::Event]) {
    for e in events {
        counts[e.kind as usize] += 1;
    }
}

/// With `--no-history`: `tracks.txt` and `events.json` written as trajectories become final,
/// and the counts of the summary.
struct Streamed {
    tracks: Option<io::StagedWriter>,
    events: Option<io::StagedWriter>,
    /// Events written so far (the first one has no comma before it).
    written_events: usize,
    /// Trajectories handed out (a long one handed out in pieces counts once).
    objects: usize,
    pruned: usize,
    by_kind: EventCounts,
    /// Ids handed out while still in view: their next pieces are not new objects.
    in_pieces: std::collections::HashSet<u64>,
}

impl Streamed {
    fn create(out: &Path, wanted: Wanted) -> Result<Self> {
        let events = if wanted.events {
            let mut events = io::StagedWriter::create(&out.join("events.json"))?;
            events.write_all(b"[")?;
            Some(events)
        } else {
            None
        };
        let tracks = if wanted.tracks {
            Some(io::StagedWriter::create(&out.join("tracks.txt"))?)
        } else {
            None
        };
        Ok(Streamed {
            tracks,
            events,
            written_events: 0,
            objects: 0,
            pruned: 0,
            by_kind: EventCounts::default(),
            in_pieces: std::collections::HashSet::new(),
        })
    }

    /// Appends what became final (`visible`: the ids in view in that frame).
    fn add(
        &mut self,
        s: &TrackingSummary,
        visible: &[fluxcore::TrackedObject],
        names: &[OsString],
    ) -> Result<()> {
        if s.trajectories.is_empty() && s.events.is_empty() && s.pruned.is_empty() {
            return Ok(());
        }
        if let Some(tracks) = &mut self.tracks {
            tracks.write_all(mot_text(s).as_bytes())?;
        }
        if let Some(events) = &mut self.events {
            let mut text = String::new();
            for e in &s.events {
                text.push_str(if self.written_events == 0 {
                    "\n"
                } else {
                    ",\n"
                });
                text.push_str(&event_line(e, names));
                self.written_events += 1;
            }
            events.write_all(text.as_bytes())?;
        }
        count_events(&mut self.by_kind, &s.events);
        for t in &s.trajectories {
            let open = visible.iter().any(|o| o.id == t.id);
            let continued = if open {
                !self.in_pieces.insert(t.id)
            } else {
                self.in_pieces.remove(&t.id)
            };
            if !continued {
                self.objects += 1;
            }
        }
        self.pruned += s.pruned.len();
        Ok(())
    }

    /// Closes both files; commit the results to publish them.
    fn finish(self) -> Result<(Option<io::StagedFile>, Option<io::StagedFile>)> {
        let close: &[u8] = if self.written_events == 0 {
            b"]\n"
        } else {
            b"\n]\n"
        };
        let events = match self.events {
            Some(mut e) => {
                e.write_all(close)?;
                Some(e.finish()?)
            }
            None => None,
        };
        Ok((self.tracks.map(|t| t.finish()).transpose()?, events))
    }
}

/// The first frame of an input, for messages: its first image, or the video.
fn first_frame(input: &Input) -> &Path {
    match input {
        Input::Folder { paths, .. } => paths.first().map_or(input.path(), |p| p.as_path()),
        Input::Video(v) => &v.path,
    }
}

/// The RGB frames paired with the IR frames: the same count, and the same size as the IR
/// frames unless they are `warped` by a homography.
fn rgb_inputs(
    args: &TrackArgs,
    rgb: Option<Result<Input>>,
    ir: &Input,
    warped: bool,
) -> Result<Option<Input>> {
    let (Some(dir), Some(rgb)) = (&args.rgb, rgb) else {
        return Ok(None);
    };
    let rgb = rgb?;
    if rgb.len() != ir.len() {
        return Err(CliError::CountMismatch {
            ir: args.ir.clone(),
            ir_frames: ir.len(),
            rgb: dir.clone(),
            rgb_frames: rgb.len(),
        });
    }
    let (h, header) = (rgb.header(), ir.header());
    if !warped && (h.width, h.height) != (header.width, header.height) {
        return Err(CliError::Usage(format!(
            "the RGB frames ({}, ...) are {}x{} but the IR frames ({}, ...) are \
             {}x{}; the two must be registered to the same size, or give --homography \
             H.txt (from `fluxtrack register`) to warp the colour frames onto the IR grid",
            first_frame(&rgb).display(),
            h.width,
            h.height,
            first_frame(ir).display(),
            header.width,
            header.height
        )));
    }
    Ok(Some(rgb))
}

/// The frames of one input, in order: images decoded ahead on a thread of their own, or a
/// video's frames from its reader (ffmpeg).
enum Stream<T: FrameBuf + overlap::DecodeInto> {
    Folder(overlap::FolderReader<T>),
    Video {
        reader: Box<VideoReader<T>>,
        waited: Duration,
    },
}

impl<T: FrameBuf + overlap::DecodeInto> Stream<T> {
    fn open(input: &Input) -> Result<Self> {
        Ok(match input {
            Input::Folder { paths, header, .. } => {
                Stream::Folder(overlap::FolderReader::open(paths.clone(), *header)?)
            }
            Input::Video(info) => Stream::Video {
                reader: Box::new(VideoReader::open(info)?),
                waited: Duration::ZERO,
            },
        })
    }

    fn next_frame(&mut self) -> Result<Option<T>> {
        match self {
            Stream::Folder(r) => r.next_frame(),
            Stream::Video { reader, waited } => {
                let t0 = Instant::now();
                let f = reader.next_frame();
                *waited += t0.elapsed();
                f
            }
        }
    }

    fn recycle(&self, frame: T) {
        match self {
            Stream::Folder(r) => r.recycle(frame),
            Stream::Video { reader, .. } => reader.recycle(frame),
        }
    }

    /// Stops reading; the time spent decoding (`None` for a video: ffmpeg decodes it), and
    /// waiting for frames.
    fn finish(&mut self) -> (Option<Duration>, Duration) {
        match self {
            Stream::Folder(r) => {
                let (busy, waited) = r.finish();
                (Some(busy), waited)
            }
            Stream::Video { waited, .. } => (None, *waited),
        }
    }
}

/// The checked input frames of a run.
struct Sources {
    ir: Stream<Frame>,
    rgb: Option<Stream<Array3<u8>>>,
    /// Whether the output names are numbered (a video): more are made as frames come.
    numbered: bool,
    frames: usize,
}

impl Sources {
    /// The next IR frame and its RGB frame; `None` when either input has ended.
    fn next_pair(&mut self) -> Result<Option<(Frame, Option<Array3<u8>>)>> {
        let Some(ir) = self.ir.next_frame()? else {
            return Ok(None);
        };
        let rgb = match &mut self.rgb {
            Some(s) => match s.next_frame()? {
                Some(c) => Some(c),
                None => return Ok(None),
            },
            None => None,
        };
        Ok(Some((ir, rgb)))
    }
}

/// Decodes, tracks and writes every frame into the staging folders of `out` (and, with
/// `--no-history`, what became final into `streamed`); also returns the frames read.
fn track_frames(
    pipeline: &mut Pipeline,
    out: &mut Outputs,
    mut streamed: Option<&mut Streamed>,
    mut sources: Sources,
    motion: &mut MotionRange,
    contours: &mut ContourTally,
) -> Result<(TrackingSummary, usize, (Option<Duration>, Duration))> {
    let draw = out.draw;
    let progress = io::progress_bar(sources.frames as u64, "track");
    let homography = pipeline.config().homography;
    // Backgrounds of the overlays for the frames still in flight.
    let mut backgrounds: VecDeque<Array3<u8>> = VecDeque::new();
    let mut read = 0usize;
    let result = (|| -> Result<TrackingSummary> {
        while let Some((ir, rgb)) = sources.next_pair()? {
            io::check_interrupted()?;
            if sources.numbered && out.names.len() <= read {
                out.names.push(video::numbered_name(read));
            }
            read += 1;
            if draw {
                backgrounds.push_back(match (&rgb, &homography) {
                    (Some(c), Some(h)) => warped_background(h, c, ir.view().dim())?,
                    (Some(c), None) => c.clone(),
                    (None, _) => grey_to_rgb(&ir),
                });
            }
            let rgb_view = rgb.as_ref().map(|a| ColorView::U8(a.view()));
            if let Some(f) = pipeline.update(ir.view(), rgb_view)? {
                motion.add(f.motion_stats);
                contours.add(f.segment_stats);
                out.write(&f, &next_background(&mut backgrounds, draw))?;
                if let Some(st) = streamed.as_deref_mut() {
                    st.add(f.ended, f.objects, &out.names)?;
                    out.forget_trails(&f);
                }
                progress.inc(1);
            }
            sources.ir.recycle(ir);
            if let (Some(s), Some(c)) = (&sources.rgb, rgb) {
                s.recycle(c);
            }
        }
        let (tail, summary): (Vec<OwnedFrameOutput>, TrackingSummary) = pipeline.finish()?;
        for f in &tail {
            motion.add(f.motion_stats);
            contours.add(f.segment_stats);
            let bg = next_background(&mut backgrounds, draw);
            out.write(&f.view(), &bg)?;
            if let Some(st) = streamed.as_deref_mut() {
                st.add(&f.ended, &f.objects, &out.names)?;
            }
            progress.inc(1);
        }
        if let Some(st) = streamed {
            st.add(&summary, &[], &out.names)?;
        }
        Ok(summary)
    })();
    progress.finish_and_clear();
    result.map(|s| (s, read, sources.finish()))
}

impl Sources {
    /// Stops reading; the time spent decoding the inputs (`None` if one is a video) and
    /// waiting for them.
    fn finish(&mut self) -> (Option<Duration>, Duration) {
        let (busy, waited) = self.ir.finish();
        match &mut self.rgb {
            None => (busy, waited),
            Some(rgb) => {
                let (b, w) = rgb.finish();
                (busy.zip(b).map(|(x, y)| x + y), waited + w)
            }
        }
    }
}

/// Writes `tracks.txt` and `events.json` (or closes their streamed copies), then publishes
/// everything: all is written and synced before anything appears in OUT. `video` is the
/// overlay video, its frames all sent.
fn publish(
    args: &TrackArgs,
    out: Outputs,
    video: Option<VideoWriter>,
    summary: &TrackingSummary,
    streamed: Option<Streamed>,
    wanted: Wanted,
) -> Result<()> {
    let Outputs {
        masks,
        motion,
        overlays,
        names,
        ..
    } = out;
    // Waits for the encoder: its failure is an error before anything is published.
    let video = video.map(VideoWriter::finish).transpose()?;
    let (tracks, events_file) = match streamed {
        Some(st) => st.finish()?,
        None => (
            wanted
                .tracks
                .then(|| {
                    io::StagedFile::write(
                        &args.out.join("tracks.txt"),
                        mot_text(summary).as_bytes(),
                    )
                })
                .transpose()?,
            wanted
                .events
                .then(|| {
                    io::StagedFile::write(
                        &args.out.join("events.json"),
                        events_json(summary, &names).as_bytes(),
                    )
                })
                .transpose()?,
        ),
    };
    io::check_interrupted()?;
    // The writer synced each file. In parallel: replacing a folder removes the previous
    // run's files, and removals in different folders do not wait for each other.
    let stages: Vec<Staging> = [masks, motion, overlays].into_iter().flatten().collect();
    stages
        .into_par_iter()
        .try_for_each(|stage| stage.commit_synced().map(drop))?;
    for file in [video, tracks, events_file].into_iter().flatten() {
        file.commit()?;
    }
    Ok(())
}

/// Runs `fluxtrack track`.
pub fn run(args: &TrackArgs) -> Result<TrackSummary> {
    let start = Instant::now();
    let mut config = pipeline_config(args.config.as_deref(), args.preset)?;
    if let Some(t) = args.threshold {
        config.flux.threshold = t;
    }
    if let Some(m) = args.motion {
        config.motion.source = m;
    }
    if let Some(s) = args.object_scale {
        config.object_scale = s;
    }
    if let Some(p) = &args.homography {
        config.homography = Some(crate::register::read_homography(p)?);
    }
    config.validate()?;
    if config.motion.source == MotionSource::Rgb && args.rgb.is_none() {
        return Err(CliError::Usage(
            "--motion rgb needs the colour frames (--rgb DIR)".into(),
        ));
    }
    let mut motion = MotionRange::new(config.flux.threshold);
    let mut contours = ContourTally::default();
    // Both at once: probing a video starts an ffprobe process, which takes a while.
    let (ir, rgb) = rayon::join(
        || Input::open(&args.ir),
        || args.rgb.as_deref().map(Input::open),
    );
    let ir = ir?;
    let inputs: Vec<&Path> = std::iter::once(args.ir.as_path())
        .chain(args.rgb.as_deref())
        .collect();
    io::check_output_apart(&args.out, &inputs)?;
    // The video may go into OUT (beside masks/, motion/ ...), never over an input.
    if let Some(v) = &args.overlay_video {
        io::check_output_apart(v, &inputs)?;
    }
    let rgb = rgb_inputs(args, rgb, &ir, config.homography.is_some())?;
    let rate = video::frame_rate(args.fps, &ir)?;
    let rate_from = match (args.fps, ir.rate()) {
        (Some(_), _) => "--fps",
        (None, Some(_)) => "the video's rate",
        (None, None) => "the default for folders",
    };
    // The settings are given for 30 fps: identical at 30, scaled otherwise.
    let config = config.for_frame_rate(rate.fps);
    config.validate()?;
    let header = ir.header();
    let roi = match &args.roi {
        Some(p) => Some(crate::register::read_roi(p, header, &args.ir)?),
        None => None,
    };
    let names = ir.output_names("masks")?;
    let (h, w) = (header.height as usize, header.width as usize);
    let object_scale = (
        config.object_scale.resolve((h, w)),
        match (config.object_scale, args.object_scale) {
            (ObjectScale::Auto, _) => format!("auto: {w}x{h} against 320x240"),
            (_, Some(_)) => "--object-scale".to_string(),
            _ => "the settings".to_string(),
        },
    );
    let mut pipeline = Pipeline::new(config)?.with_keep_history(!args.no_history);
    pipeline.set_roi(roi.as_ref().map(|r| r.view()))?;
    let wanted = Wanted::of(args);
    io::create_out(&args.out)?;
    let stage = |want: bool, name: &str| -> Result<Option<Staging>> {
        want.then(|| Staging::create(&args.out, name)).transpose()
    };
    let video = match &args.overlay_video {
        Some(path) => {
            let (w, h) = (header.width as usize, header.height as usize);
            Some(VideoWriter::create(path, w, h, &rate)?)
        }
        None => None,
    };
    let draw = wanted.overlays || video.is_some();
    let mut out = Outputs {
        writer: overlap::Writer::start(header.width as usize, header.height as usize, video)?,
        masks: stage(wanted.masks, "masks")?,
        motion: stage(wanted.motion, "motion")?,
        overlays: stage(wanted.overlays, "overlays")?,
        draw,
        names,
        trails: HashMap::new(),
    };
    let mut streamed = if args.no_history {
        Some(Streamed::create(&args.out, wanted)?)
    } else {
        None
    };
    let sources = Sources {
        ir: Stream::open(&ir)?,
        rgb: match &rgb {
            Some(r) => Some(Stream::open(r)?),
            None => None,
        },
        numbered: matches!(ir, Input::Video(_)),
        frames: ir.len(),
    };
    let (summary, frames, (read, read_wait)) = track_frames(
        &mut pipeline,
        &mut out,
        streamed.as_mut(),
        sources,
        &mut motion,
        &mut contours,
    )?;
    let mut events = EventCounts::default();
    count_events(&mut events, &summary.events);
    let (mut objects, mut pruned) = (summary.trajectories.len(), summary.pruned.len());
    if let Some(st) = &streamed {
        // `summary` was streamed too.
        (objects, pruned, events) = (st.objects, st.pruned, st.by_kind);
    }
    let (video, written) = out.writer.finish()?;
    let t0 = Instant::now();
    publish(args, out, video, &summary, streamed, wanted)?;
    let t = pipeline.stage_times();
    Ok(TrackSummary {
        frames,
        wall: start.elapsed(),
        stages: [t.motion, t.segment, t.track],
        io: TimeSpent {
            read,
            read_wait,
            write: written,
            publish: t0.elapsed(),
        },
        objects,
        pruned,
        events,
        motion,
        contours,
        out: args.out.clone(),
        rate: (rate.fps, rate_from),
        object_scale,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_strings_are_escaped() {
        assert_eq!(json_string("a\"b\\c\n"), "\"a\\\"b\\\\c\\u000a\"");
    }

    #[test]
    fn id_colours_differ_for_neighbouring_ids() {
        assert_ne!(id_color(1), id_color(2));
        assert_ne!(id_color(2), id_color(3));
    }
}
