//! Reading ahead and writing behind: the frames of an image folder are decoded on a thread
//! of their own, and the result images are encoded and written on another, so that the
//! pipeline's workers do not wait for a file while there is a frame to compute.
//!
//! Both queues are bounded (back-pressure: a slow disk slows the run instead of filling the
//! memory), and the buffers travel back to be reused, so that a long run allocates no
//! frame buffers after its first few frames. Each thread counts the time it was busy, for
//! the summary's account of where the time went.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender, SyncSender};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use image::{ColorType, DynamicImage, ExtendedColorType, ImageDecoder};
use ndarray::Array3;

use crate::error::{CliError, Result};
use crate::io::{self, Frame, Header};
use crate::video::VideoWriter;

/// Frames decoded ahead of the pipeline, per input.
const READ_AHEAD: usize = 4;
/// Frames of results waiting to be written.
const WRITE_BEHIND: usize = 4;
/// Files written and waiting to be synced (each holds a file descriptor).
const SYNC_BEHIND: usize = 32;

/// A frame type an image file decodes into, reusing a buffer of an earlier frame.
pub trait DecodeInto: Send + Sized + 'static {
    /// Decodes `path` (of the size and depth `header` says) into `reuse` when it has the
    /// right shape and the file needs no conversion, into a new buffer otherwise.
    fn decode_into(path: &Path, header: Header, reuse: Option<Self>) -> Result<Self>;
}

/// Opens `path`'s decoder and checks its size against the header's.
fn decoder(path: &Path, header: Header) -> Result<impl ImageDecoder> {
    let decoder = io::open(path)?
        .into_decoder()
        .map_err(|source| CliError::Decode {
            path: path.to_path_buf(),
            source,
        })?;
    let (w, h) = decoder.dimensions();
    if (w, h) != (header.width, header.height) {
        return Err(CliError::Internal(format!(
            "{} decoded as {w}x{h}, unlike its header",
            path.display()
        )));
    }
    Ok(decoder)
}

fn read_into(path: &Path, decoder: impl ImageDecoder, buf: &mut [u8]) -> Result<()> {
    decoder.read_image(buf).map_err(|source| CliError::Decode {
        path: path.to_path_buf(),
        source,
    })
}

/// The whole image of an opened decoder (for a file that cannot be read into a buffer).
fn image_of(path: &Path, decoder: impl ImageDecoder) -> Result<DynamicImage> {
    DynamicImage::from_decoder(decoder).map_err(|source| CliError::Decode {
        path: path.to_path_buf(),
        source,
    })
}

impl DecodeInto for Frame {
    fn decode_into(path: &Path, header: Header, reuse: Option<Self>) -> Result<Self> {
        let shape = (header.height as usize, header.width as usize);
        let d = decoder(path, header)?;
        if let Some(Frame::U8(mut a)) = reuse {
            let straight = header.depth == io::Depth::Eight && d.color_type() == ColorType::L8;
            if let (true, true, Some(buf)) = (straight, a.dim() == shape, a.as_slice_mut()) {
                read_into(path, d, buf)?;
                return Ok(Frame::U8(a));
            }
        }
        io::frame_from(path, image_of(path, d)?, header)
    }
}

impl DecodeInto for Array3<u8> {
    fn decode_into(path: &Path, header: Header, reuse: Option<Self>) -> Result<Self> {
        let shape = (header.height as usize, header.width as usize, 3);
        let d = decoder(path, header)?;
        if let Some(mut a) = reuse {
            let straight = d.color_type() == ColorType::Rgb8;
            if let (true, true, Some(buf)) = (straight, a.dim() == shape, a.as_slice_mut()) {
                read_into(path, d, buf)?;
                return Ok(a);
            }
        }
        io::rgb_from(path, image_of(path, d)?, header.width, header.height)
    }
}

/// The frames of an image folder, decoded in order on a thread of their own.
pub struct FolderReader<T: DecodeInto> {
    frames: Option<Receiver<Result<T>>>,
    recycled: Sender<T>,
    thread: Option<JoinHandle<Duration>>,
    /// Time the decoding thread was busy, once it has ended.
    busy: Duration,
    /// Time the caller waited for a frame.
    waited: Duration,
}

impl<T: DecodeInto> FolderReader<T> {
    /// Starts decoding `paths` (all of the size and depth `header` says).
    pub fn open(paths: Vec<PathBuf>, header: Header) -> Result<Self> {
        let (tx, frames) = sync_channel::<Result<T>>(READ_AHEAD);
        let (recycled, spare) = channel::<T>();
        let thread = thread::Builder::new()
            .name("fluxtrack-image-reader".into())
            .spawn(move || {
                let mut busy = Duration::ZERO;
                for p in &paths {
                    let t0 = Instant::now();
                    let frame = T::decode_into(p, header, spare.try_recv().ok());
                    busy += t0.elapsed();
                    let failed = frame.is_err();
                    if tx.send(frame).is_err() || failed {
                        break;
                    }
                }
                busy
            })
            .map_err(|e| CliError::Internal(format!("cannot start the image reader: {e}")))?;
        Ok(FolderReader {
            frames: Some(frames),
            recycled,
            thread: Some(thread),
            busy: Duration::ZERO,
            waited: Duration::ZERO,
        })
    }

    /// The next frame, or `None` after the last one.
    pub fn next_frame(&mut self) -> Result<Option<T>> {
        let Some(frames) = &self.frames else {
            return Ok(None);
        };
        let t0 = Instant::now();
        let next = frames.recv();
        self.waited += t0.elapsed();
        match next {
            Ok(frame) => frame.map(Some),
            Err(_) => {
                self.join();
                Ok(None)
            }
        }
    }

    /// Hands a frame back for reuse.
    pub fn recycle(&self, frame: T) {
        let _ = self.recycled.send(frame);
    }

    /// Stops the thread (a frame it is decoding is dropped) and waits for it.
    fn join(&mut self) {
        self.frames = None;
        if let Some(t) = self.thread.take() {
            self.busy = t.join().unwrap_or_default();
        }
    }

    /// Stops reading; the time spent decoding, and waiting for frames.
    pub fn finish(&mut self) -> (Duration, Duration) {
        self.join();
        (self.busy, self.waited)
    }
}

impl<T: DecodeInto> Drop for FolderReader<T> {
    fn drop(&mut self) {
        self.join();
    }
}

/// One frame's result images: their paths in the staging folders and their pixels.
#[derive(Default)]
pub struct WriteJob {
    /// FGR, 0/255, and where it goes.
    pub masks: Option<(PathBuf, Vec<u8>)>,
    /// FGM, 0/255, and where it goes.
    pub motion: Option<(PathBuf, Vec<u8>)>,
    /// The overlay (RGB), to a PNG and/or to the overlay video.
    pub overlay: Option<(Option<PathBuf>, Vec<u8>)>,
}

/// What the writing thread hands back at the end.
struct Written {
    video: Option<VideoWriter>,
    busy: Duration,
    synced: Duration,
}

/// Syncs written files to the disk on a thread of its own: a deferred write error (a full
/// disk, an I/O error) is caught before anything is published, and the wait for the disk
/// overlaps the computation instead of following it.
struct Syncer {
    files: Option<SyncSender<(PathBuf, File)>>,
    thread: Option<JoinHandle<Result<Duration>>>,
}

impl Syncer {
    fn start() -> Result<Self> {
        let (files, queue) = sync_channel::<(PathBuf, File)>(SYNC_BEHIND);
        let thread = thread::Builder::new()
            .name("fluxtrack-syncer".into())
            .spawn(move || -> Result<Duration> {
                let mut busy = Duration::ZERO;
                for (path, file) in queue {
                    let t0 = Instant::now();
                    file.sync_all()
                        .map_err(|e| CliError::io("cannot write", &path, e))?;
                    busy += t0.elapsed();
                }
                Ok(busy)
            })
            .map_err(|e| CliError::Internal(format!("cannot start the syncer: {e}")))?;
        Ok(Syncer {
            files: Some(files),
            thread: Some(thread),
        })
    }

    /// Queues a written file; an error the thread met comes back here.
    fn sync(&mut self, path: PathBuf, file: File) -> Result<()> {
        match self.files.as_ref().map(|f| f.send((path, file)).is_ok()) {
            Some(true) => Ok(()),
            _ => self.finish().and_then(|_| {
                Err(CliError::Internal(
                    "the syncer stopped before the last file".into(),
                ))
            }),
        }
    }

    /// Waits until every queued file is synced; the time the thread was busy.
    fn finish(&mut self) -> Result<Duration> {
        self.files = None;
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| CliError::Internal("the syncer thread panicked".into()))?,
            None => Err(CliError::Internal("the syncer was finished twice".into())),
        }
    }
}

impl Drop for Syncer {
    fn drop(&mut self) {
        self.files = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Where the writing threads' time went.
#[derive(Debug, Clone, Copy, Default)]
pub struct WriteTimes {
    /// Encoding and writing the images (and the overlay video's frames).
    pub write: Duration,
    /// Syncing the files to the disk.
    pub sync: Duration,
    /// Time the caller waited for the writer (its queue full, and at the end).
    pub waited: Duration,
}

/// Encodes and writes the result images on a thread of their own, in order; each file is
/// then synced on another thread.
pub struct Writer {
    jobs: Option<SyncSender<WriteJob>>,
    spare: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<Result<Written>>>,
    width: usize,
    height: usize,
    waited: Duration,
}

fn write_job(
    job: WriteJob,
    (w, h): (usize, usize),
    video: &mut Option<VideoWriter>,
    syncer: &mut Syncer,
    done: &Sender<Vec<u8>>,
) -> Result<()> {
    for (path, px) in [job.masks, job.motion].into_iter().flatten() {
        let file = io::write_png_file(&path, w, h, &px, ExtendedColorType::L8)?;
        syncer.sync(path, file)?;
        let _ = done.send(px);
    }
    if let Some((path, px)) = job.overlay {
        if let Some(p) = path {
            let file = io::write_png_file(&p, w, h, &px, ExtendedColorType::Rgb8)?;
            syncer.sync(p, file)?;
        }
        if let Some(v) = video {
            v.push(&px)?;
        }
        let _ = done.send(px);
    }
    Ok(())
}

impl Writer {
    /// Starts the writing thread for `width x height` images (and the overlay video).
    pub fn start(width: usize, height: usize, mut video: Option<VideoWriter>) -> Result<Self> {
        let (jobs, queue) = sync_channel::<WriteJob>(WRITE_BEHIND);
        let (done, spare) = channel::<Vec<u8>>();
        let thread = thread::Builder::new()
            .name("fluxtrack-writer".into())
            .spawn(move || -> Result<Written> {
                let mut syncer = Syncer::start()?;
                let mut busy = Duration::ZERO;
                for job in queue {
                    let t0 = Instant::now();
                    write_job(job, (width, height), &mut video, &mut syncer, &done)?;
                    busy += t0.elapsed();
                }
                let synced = syncer.finish()?;
                Ok(Written {
                    video,
                    busy,
                    synced,
                })
            })
            .map_err(|e| CliError::Internal(format!("cannot start the writer: {e}")))?;
        Ok(Writer {
            jobs: Some(jobs),
            spare,
            thread: Some(thread),
            width,
            height,
            waited: Duration::ZERO,
        })
    }

    /// A buffer of `len` bytes, reused when one came back.
    pub fn buffer(&self, len: usize) -> Vec<u8> {
        let mut b = self.spare.try_recv().unwrap_or_default();
        b.clear();
        b.reserve(len);
        b
    }

    /// Queues one frame's images; an error the writing thread met comes back here.
    pub fn send(&mut self, job: WriteJob) -> Result<()> {
        let t0 = Instant::now();
        let sent = self.jobs.as_ref().map(|j| j.send(job).is_ok());
        self.waited += t0.elapsed();
        match sent {
            Some(true) => Ok(()),
            // The thread stopped: its error says why.
            _ => self.finish().and_then(|_| {
                Err(CliError::Internal(
                    "the writer stopped before the last frame".into(),
                ))
            }),
        }
    }

    /// Waits until everything queued is written and synced to the disk; returns the
    /// overlay video (to finish and publish) and the times spent.
    pub fn finish(&mut self) -> Result<(Option<VideoWriter>, WriteTimes)> {
        self.jobs = None;
        let Some(t) = self.thread.take() else {
            return Err(CliError::Internal("the writer was finished twice".into()));
        };
        let t0 = Instant::now();
        let written = t
            .join()
            .map_err(|_| CliError::Internal("the writer thread panicked".into()))??;
        self.waited += t0.elapsed();
        let times = WriteTimes {
            write: written.busy,
            sync: written.synced,
            waited: self.waited,
        };
        Ok((written.video, times))
    }

    /// The size of the images written.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

impl Drop for Writer {
    /// Without a [`finish`](Writer::finish) (a run that failed): waits for the thread, so
    /// that nothing is written into a staging folder while it is being removed.
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
