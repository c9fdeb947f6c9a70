//! `fluxtrack motion`: flux tensor motion masks for a folder of frames or a video file.
//!
//! Pipeline: a reader thread decodes the frames in order (a few at a time, in parallel on
//! rayon's global pool; for a video, ffmpeg decodes and [`VideoReader`]'s thread cuts its
//! output into frames, whose buffers the detector hands back) into a bounded channel; the
//! detector runs on the calling thread; the
//! masks go through a second bounded channel to a writer thread that encodes them as PNG in
//! parallel on the same pool. Everything is written into a staging folder that becomes
//! `OUT/motion` only once every mask is on disk.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread;
use std::time::{Duration, Instant};

use clap::Args;
use fluxcore::{FluxConfig, FluxTensor};
use indicatif::ProgressBar;
use rayon::prelude::*;

use crate::config::FluxArgs;
use crate::error::{CliError, Result};
use crate::io::{self, Frame, Header, Staging};
use crate::video::{self, Input, VideoReader};

/// Frames decoded ahead of the detector, and masks waiting for the encoder.
const QUEUE: usize = 16;

/// Options of `fluxtrack motion`.
#[derive(Args, Debug, Clone)]
pub struct MotionArgs {
    /// Folder of frames: every .png, .bmp, .jpg, .jpeg, .tif, .tiff (any case), in natural
    /// order of their names (frame2 before frame10); 8- or 16-bit, grey or colour (converted
    /// to grey), all of one size and bit depth. Or a video file (mp4, mkv, avi, mov ...,
    /// read with FFmpeg: colour as its luma, grey formats of more than 8 bits as 16-bit)
    #[arg(long, short, value_name = "DIR|VIDEO")]
    pub input: PathBuf,
    /// Output folder: the masks go to OUT/motion/<input stem>.png (0/255 8-bit grey;
    /// 000001.png ... for a video), which appears only when every mask is written and
    /// replaces an existing OUT/motion
    #[arg(long, short, value_name = "OUT")]
    pub out: PathBuf,
    /// Worker threads for the detector and the PNG encoding (0 = one per core)
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub threads: usize,
    /// Region of interest: an image of the frames' size whose nonzero pixels are watched
    /// (CDnet's ROI.bmp); outside it nothing is motion, and what moves there does not
    /// reach the masks inside
    #[arg(long, value_name = "MASK.png")]
    pub roi: Option<PathBuf>,
    /// Detector settings.
    #[command(flatten)]
    pub flux: FluxArgs,
}

/// What a run did, for the summary line.
#[derive(Debug, Clone)]
pub struct MotionSummary {
    /// Frames processed.
    pub frames: usize,
    /// Wall time of the whole run, reading and writing included.
    pub wall: Duration,
    /// Time spent inside the detector.
    pub detector: Duration,
    /// The folder holding the masks.
    pub masks: PathBuf,
}

impl std::fmt::Display for MotionSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let fps = |d: Duration| io::fps(self.frames, d);
        write!(
            f,
            "{} frames in {:.2} s: {:.1} fps overall, {:.1} fps detector alone; masks in {}",
            self.frames,
            self.wall.as_secs_f64(),
            fps(self.wall),
            fps(self.detector),
            self.masks.display()
        )
    }
}

/// Runs `fluxtrack motion`.
pub fn run(args: &MotionArgs) -> Result<MotionSummary> {
    let start = Instant::now();
    let config = args.flux.resolve()?;
    let input = Input::open(&args.input)?;
    io::check_output_apart(&args.out, &[&args.input])?;
    let names = input.output_names("motion")?;
    let roi = match &args.roi {
        Some(p) => Some(crate::register::read_roi(p, input.header(), &args.input)?),
        None => None,
    };

    let staging = Staging::create(&args.out, "motion")?;
    let progress = io::progress_bar(input.len() as u64, "motion");
    let detector = pipeline(
        input,
        names,
        (config, roi),
        staging.path(),
        progress.clone(),
    );
    progress.finish_and_clear();
    let (detector, n) = detector?;
    let masks = staging.commit()?;
    Ok(MotionSummary {
        frames: n,
        wall: start.elapsed(),
        detector,
        masks,
    })
}

/// Where the detector's frames come from.
enum Source {
    /// The reader thread of a folder, and the frame count.
    Folder(Receiver<Result<Frame>>, usize),
    /// A video.
    Video(Box<VideoReader<Frame>>),
}

impl Source {
    fn next(&mut self) -> Option<Result<Frame>> {
        match self {
            Source::Folder(rx, _) => rx.recv().ok(),
            Source::Video(v) => v.next_frame().transpose(),
        }
    }

    fn recycle(&self, frame: Frame) {
        if let Source::Video(v) = self {
            v.recycle(frame);
        }
    }
}

/// Reads, detects and writes every frame; returns the time spent in the detector and the
/// frames processed.
fn pipeline(
    input: Input,
    names: Vec<OsString>,
    (config, roi): (FluxConfig, Option<ndarray::Array2<bool>>),
    dir: &Path,
    progress: ProgressBar,
) -> Result<(Duration, usize)> {
    let header = input.header();
    let (width, height) = (header.width as usize, header.height as usize);
    let (frames, reader) = match input {
        Input::Video(info) => (Source::Video(Box::new(VideoReader::open(&info)?)), None),
        Input::Folder { paths, .. } => {
            let n = paths.len();
            let (rx, reader) = read_folder(paths, header)?;
            (Source::Folder(rx, n), Some(reader))
        }
    };
    let numbered = matches!(frames, Source::Video(_));

    let (mask_tx, mask_rx) = sync_channel::<(u64, Vec<u8>)>(QUEUE);
    let out_dir = dir.to_path_buf();
    let writer = thread::Builder::new()
        .name("fluxtrack-writer".into())
        .spawn(move || -> Result<usize> {
            // Batches of masks encoded in parallel. The pool's workers never block on the
            // channel (only this thread does), so the detector's own parallel passes always
            // find free workers.
            let batch_len = 2 * rayon::current_num_threads().max(1);
            let mut written = 0;
            while let Ok(first) = mask_rx.recv() {
                let mut batch = vec![first];
                while batch.len() < batch_len {
                    match mask_rx.try_recv() {
                        Ok(item) => batch.push(item),
                        Err(_) => break,
                    }
                }
                batch.par_iter().try_for_each(|(index, pixels)| {
                    let name = match names.get(*index as usize) {
                        Some(n) => n.clone(),
                        // A video may hold more frames than its packets promised.
                        None if numbered => video::numbered_name(*index as usize),
                        None => {
                            return Err(CliError::Internal(format!(
                                "result for unknown frame {index}"
                            )))
                        }
                    };
                    io::write_gray8(&out_dir.join(name), width, height, pixels)?;
                    progress.inc(1);
                    Ok::<(), CliError>(())
                })?;
                written += batch.len();
            }
            Ok(written)
        })
        .map_err(|e| CliError::Internal(format!("cannot start the writer thread: {e}")))?;

    let detected = detect(frames, mask_tx, (config, roi));
    // Both channels are closed now: the reader stops at its next send, the writer drains.
    let read = match reader {
        Some(r) => r
            .join()
            .map_err(|_| CliError::Internal("the reader thread panicked".into())),
        None => Ok(()),
    };
    let written = writer
        .join()
        .map_err(|_| CliError::Internal("the writer thread panicked".into()))
        .and_then(|r| r);
    read?;
    match (detected, written) {
        // A failed writer closes its channel, which the detector sees as WriterGone.
        (_, Err(e)) => Err(e),
        (Err(e), Ok(_)) => Err(e),
        (Ok((elapsed, n)), Ok(count)) if count == n => Ok((elapsed, n)),
        (Ok((_, n)), Ok(count)) => Err(CliError::Internal(format!(
            "{count} masks written for {n} frames"
        ))),
    }
}

/// The reader thread of a folder: decodes the images in order into a bounded channel.
fn read_folder(
    inputs: Vec<PathBuf>,
    header: Header,
) -> Result<(Receiver<Result<Frame>>, thread::JoinHandle<()>)> {
    let (frame_tx, frame_rx) = sync_channel::<Result<Frame>>(QUEUE);
    let reader = thread::Builder::new()
        .name("fluxtrack-reader".into())
        .spawn(move || {
            // Decodes a few frames at a time in parallel on the pool, delivering them in
            // order; stops at the first error or when the detector hangs up.
            let chunk = rayon::current_num_threads().max(1);
            for paths in inputs.chunks(chunk) {
                let frames: Vec<Result<Frame>> =
                    paths.par_iter().map(|p| io::decode(p, header)).collect();
                for frame in frames {
                    let failed = frame.is_err();
                    if frame_tx.send(frame).is_err() || failed {
                        return;
                    }
                }
            }
        })
        .map_err(|e| CliError::Internal(format!("cannot start the reader thread: {e}")))?;
    Ok((frame_rx, reader))
}

/// The detector loop: frames in, masks (0/255 bytes, tagged with the frame index) out.
fn detect(
    mut frames: Source,
    masks: SyncSender<(u64, Vec<u8>)>,
    (config, roi): (FluxConfig, Option<ndarray::Array2<bool>>),
) -> Result<(Duration, usize)> {
    let writer_gone = || CliError::Internal("the mask writer stopped".into());
    let to_bytes = |mask: ndarray::ArrayView2<'_, bool>| -> Vec<u8> {
        let mut px = Vec::with_capacity(mask.len());
        io::extend_mask_bytes(&mut px, mask, |m| m);
        px
    };
    let mut ft = FluxTensor::new(config)?;
    ft.set_roi(roi.as_ref().map(|r| r.view()))?;
    let mut elapsed = Duration::ZERO;
    let mut received = 0usize;
    while let Some(frame) = frames.next() {
        io::check_interrupted()?;
        let frame = frame?;
        received += 1;
        let t0 = Instant::now();
        let result = ft.push(frame.view())?;
        elapsed += t0.elapsed();
        if let Some(r) = result {
            let item = (r.index, to_bytes(r.mask));
            masks.send(item).map_err(|_| writer_gone())?;
        }
        frames.recycle(frame);
    }
    if let Source::Folder(_, n) = frames {
        if received != n {
            return Err(CliError::Internal(format!(
                "the reader delivered {received} of {n} frames"
            )));
        }
    }
    let mut tail = Vec::new();
    let t0 = Instant::now();
    ft.flush_each(|r| tail.push((r.index, to_bytes(r.mask))));
    elapsed += t0.elapsed();
    for item in tail {
        masks.send(item).map_err(|_| writer_gone())?;
    }
    Ok((elapsed, received))
}
