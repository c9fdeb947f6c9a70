//! Video files in and out through the `ffmpeg` and `ffprobe` programs (see docs/design.md,
//! "Video files", for why subprocesses rather than linked libav).
//!
//! Reading: `ffprobe` gives the size, pixel format, frame rate and frame count; `ffmpeg`
//! decodes to raw grey (8- or 16-bit) or RGB frames on its stdout, which a reader thread
//! cuts into frames, a few ahead of the consumer, in buffers the consumer hands back
//! (memory stays bounded and no frame is allocated once the queue is full). A file that
//! ends early gives the frames that could be read and a warning on stderr.
//!
//! Writing: RGB frames go through a writer thread into `ffmpeg`'s stdin, encoded as H.264
//! into the temporary sibling of the output, which is renamed into place only when ffmpeg
//! has finished without error.

use std::ffi::OsString;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, sync_channel, Receiver, Sender};
use std::thread::{self, JoinHandle};

use ndarray::{Array2, Array3};

use crate::error::{CliError, Result};
use crate::io::{self, Depth, Frame, Header, StagedFile};

/// Frames decoded ahead of the consumer.
const QUEUE: usize = 4;
/// Lines of ffmpeg's messages quoted in an error or warning.
const TAIL_LINES: usize = 4;

/// Frames per second of a sequence, with the form ffmpeg is given (a video's own fraction,
/// such as `30000/1001`, is passed on exactly).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRate {
    /// Frames per second.
    pub fps: f64,
    /// The same for ffmpeg's `-framerate`.
    pub ffmpeg: String,
}

impl FrameRate {
    /// A rate given as a number (`--fps`).
    pub fn from_fps(fps: f64) -> Result<Self> {
        if !fps.is_finite() || fps <= 0.0 || fps > 1000.0 {
            return Err(CliError::Usage(format!(
                "--fps must be a number of frames per second in (0, 1000], got {fps}"
            )));
        }
        Ok(FrameRate {
            fps,
            ffmpeg: format!("{fps}"),
        })
    }

    /// A fraction from ffprobe (`30/1`, `30000/1001`); `None` for `0/0` or nonsense.
    fn parse(text: &str) -> Option<Self> {
        let (n, d) = text.trim().split_once('/')?;
        let (n, d): (u64, u64) = (n.parse().ok()?, d.parse().ok()?);
        if n == 0 || d == 0 {
            return None;
        }
        let fps = n as f64 / d as f64;
        (fps.is_finite() && fps > 0.0 && fps <= 1000.0).then(|| FrameRate {
            fps,
            ffmpeg: format!("{n}/{d}"),
        })
    }
}

/// What `ffprobe` says of the first video stream of a file.
#[derive(Debug, Clone)]
pub struct VideoInfo {
    /// The file.
    pub path: PathBuf,
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// FFmpeg's pixel format (`yuv420p`, `gray`, `gray16le` ...).
    pub pix_fmt: String,
    /// Its frame rate, when the file gives one.
    pub rate: Option<FrameRate>,
    /// Frames that can be read (the stream's packets, counted by reading the file).
    pub frames: usize,
    /// Frames the header announces, where it does (mp4, mov; not Matroska).
    pub announced: Option<usize>,
}

impl VideoInfo {
    /// Depth of the grey frames read from it: 16 bits for grey formats of more than 8
    /// bits (`gray10le`, `gray12le`, `gray16le` ...), else 8 bits (colour is read as its
    /// luma).
    pub fn grey_depth(&self) -> Depth {
        let deep_grey = self.pix_fmt.starts_with("gray")
            && self.pix_fmt != "gray"
            && !self.pix_fmt.starts_with("grayf");
        if deep_grey {
            Depth::Sixteen
        } else {
            Depth::Eight
        }
    }

    /// The size and depth of its grey frames.
    pub fn header(&self) -> Header {
        Header {
            width: self.width,
            height: self.height,
            depth: self.grey_depth(),
        }
    }
}

/// The ffmpeg programs, found on PATH.
fn command(program: &'static str) -> Command {
    let mut c = Command::new(program);
    c.arg("-hide_banner").arg("-v").arg("error");
    c
}

fn spawn_error(program: &'static str, e: std::io::Error) -> CliError {
    if e.kind() == std::io::ErrorKind::NotFound {
        CliError::FfmpegMissing { program }
    } else {
        CliError::io("cannot run", program, e)
    }
}

/// The last few non-empty lines of a program's messages, joined by ` | `.
fn tail(text: &str) -> String {
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    lines[lines.len().saturating_sub(TAIL_LINES)..].join(" | ")
}

/// Reads the stream information of `path` with ffprobe (counting its packets, which reads
/// the file without decoding it).
pub fn probe(path: &Path) -> Result<VideoInfo> {
    let out = command("ffprobe")
        .args(["-count_packets", "-select_streams", "v:0", "-show_entries"])
        .arg("stream=width,height,pix_fmt,avg_frame_rate,r_frame_rate,nb_frames,nb_read_packets")
        .args(["-of", "default=noprint_wrappers=1"])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| spawn_error("ffprobe", e))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    if !out.status.success() {
        // ffprobe's last line is "<path>: <reason>".
        let last = stderr.lines().rev().find(|l| !l.trim().is_empty());
        let message = last
            .map(|l| {
                let prefix = format!("{}: ", path.display());
                l.strip_prefix(&prefix).unwrap_or(l).trim().to_string()
            })
            .unwrap_or_else(|| format!("ffprobe exited with {}", out.status));
        return Err(CliError::VideoUnreadable {
            path: path.to_path_buf(),
            message,
        });
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let field = |key: &str| -> Option<&str> {
        text.lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix('='))
            .map(str::trim)
    };
    let number = |key: &str| field(key).and_then(|v| v.parse::<u64>().ok());
    let (Some(width), Some(height)) = (number("width"), number("height")) else {
        return Err(CliError::NoVideoStream(path.to_path_buf()));
    };
    let size = |v: u64| u32::try_from(v).ok().filter(|&v| v > 0);
    let (Some(width), Some(height)) = (size(width), size(height)) else {
        return Err(CliError::UnsupportedPixel {
            path: path.to_path_buf(),
            format: format!("an empty {width}x{height} video"),
        });
    };
    let rate = field("avg_frame_rate")
        .and_then(FrameRate::parse)
        .or_else(|| field("r_frame_rate").and_then(FrameRate::parse));
    let frames = number("nb_read_packets").unwrap_or(0) as usize;
    if frames == 0 {
        return Err(CliError::VideoUnreadable {
            path: path.to_path_buf(),
            message: "its video stream holds no frame".into(),
        });
    }
    Ok(VideoInfo {
        path: path.to_path_buf(),
        width,
        height,
        pix_fmt: field("pix_fmt").unwrap_or("unknown").to_string(),
        rate,
        frames,
        announced: number("nb_frames").map(|n| n as usize),
    })
}

/// A frame buffer the reader fills from ffmpeg's raw output.
pub trait FrameBuf: Send + Sized + 'static {
    /// FFmpeg's name of the raw pixel format asked for.
    fn pix_fmt(like: &Header) -> &'static str;
    /// A buffer of the frame's size.
    fn alloc(like: &Header) -> Self;
    /// Fills the buffer from `r`; `Ok(false)` when the stream ended before the frame's
    /// first byte, an `UnexpectedEof` error when it ended inside the frame.
    fn fill(&mut self, r: &mut dyn Read, scratch: &mut Vec<u8>) -> std::io::Result<bool>;
}

/// Reads `buf` whole; `Ok(false)` on an end of stream before its first byte.
fn read_full(r: &mut dyn Read, buf: &mut [u8]) -> std::io::Result<bool> {
    let mut done = 0;
    while done < buf.len() {
        match r.read(&mut buf[done..]) {
            Ok(0) if done == 0 => return Ok(false),
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => done += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(true)
}

fn contiguous<T>(s: Option<&mut [T]>) -> std::io::Result<&mut [T]> {
    s.ok_or_else(|| std::io::Error::other("frame buffer not contiguous"))
}

impl FrameBuf for Frame {
    fn pix_fmt(like: &Header) -> &'static str {
        match like.depth {
            Depth::Eight => "gray",
            Depth::Sixteen => "gray16le",
        }
    }

    fn alloc(like: &Header) -> Self {
        let shape = (like.height as usize, like.width as usize);
        match like.depth {
            Depth::Eight => Frame::U8(Array2::zeros(shape)),
            Depth::Sixteen => Frame::U16(Array2::zeros(shape)),
        }
    }

    fn fill(&mut self, r: &mut dyn Read, scratch: &mut Vec<u8>) -> std::io::Result<bool> {
        match self {
            Frame::U8(a) => read_full(r, contiguous(a.as_slice_mut())?),
            Frame::U16(a) => {
                let px = contiguous(a.as_slice_mut())?;
                scratch.resize(2 * px.len(), 0);
                if !read_full(r, scratch)? {
                    return Ok(false);
                }
                for (p, b) in px.iter_mut().zip(scratch.chunks_exact(2)) {
                    *p = u16::from_le_bytes([b[0], b[1]]);
                }
                Ok(true)
            }
            Frame::F32(_) => Err(std::io::Error::other("no float frames from video")),
        }
    }
}

impl FrameBuf for Array3<u8> {
    fn pix_fmt(_: &Header) -> &'static str {
        "rgb24"
    }

    fn alloc(like: &Header) -> Self {
        Array3::zeros((like.height as usize, like.width as usize, 3))
    }

    fn fill(&mut self, r: &mut dyn Read, _: &mut Vec<u8>) -> std::io::Result<bool> {
        read_full(r, contiguous(self.as_slice_mut())?)
    }
}

/// What the reader thread hands over.
enum Msg<T> {
    Frame(T),
    /// The stream ended (`partial`: inside a frame).
    End {
        partial: bool,
    },
    Failed(std::io::Error),
}

/// The frames of a video file, decoded by an ffmpeg child process and cut into frames by a
/// reader thread a few frames ahead.
pub struct VideoReader<T: FrameBuf> {
    info: VideoInfo,
    child: Child,
    frames: Receiver<Msg<T>>,
    recycled: Sender<T>,
    reader: Option<JoinHandle<()>>,
    stderr: Option<JoinHandle<String>>,
    read: usize,
    done: bool,
}

/// Collects a child's messages on a thread (so that a chatty ffmpeg never blocks on a full
/// pipe).
fn collect_stderr(stderr: Option<ChildStderr>) -> Option<JoinHandle<String>> {
    let mut stderr = stderr?;
    thread::Builder::new()
        .name("fluxtrack-ffmpeg-log".into())
        .spawn(move || {
            let mut bytes = Vec::new();
            let _ = stderr.read_to_end(&mut bytes);
            String::from_utf8_lossy(&bytes).into_owned()
        })
        .ok()
}

impl<T: FrameBuf> VideoReader<T> {
    /// Starts decoding `info`'s file into frames of `T` (grey of the file's depth, or RGB).
    pub fn open(info: &VideoInfo) -> Result<Self> {
        let header = info.header();
        let mut child = command("ffmpeg")
            .arg("-nostdin")
            // One decoding thread: the pipeline's workers already hold the cores, and more
            // threads only add frame-threading latency and switching.
            .args(["-threads", "1"])
            .arg("-i")
            .arg(&info.path)
            // Every decoded frame once, whatever the timestamps say.
            .args(["-map", "0:v:0", "-vsync", "passthrough", "-f", "rawvideo"])
            .args(["-pix_fmt", T::pix_fmt(&header), "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| spawn_error("ffmpeg", e))?;
        let stderr = collect_stderr(child.stderr.take());
        let Some(mut stdout) = child.stdout.take() else {
            return Err(CliError::Internal("ffmpeg's stdout is not piped".into()));
        };
        let (tx, frames) = sync_channel::<Msg<T>>(QUEUE);
        let (recycled, spare) = channel::<T>();
        let reader = thread::Builder::new()
            .name("fluxtrack-video-reader".into())
            .spawn(move || {
                let mut scratch = Vec::new();
                loop {
                    let mut buf = spare.try_recv().unwrap_or_else(|_| T::alloc(&header));
                    let msg = match buf.fill(&mut stdout, &mut scratch) {
                        Ok(true) => Msg::Frame(buf),
                        Ok(false) => Msg::End { partial: false },
                        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                            Msg::End { partial: true }
                        }
                        Err(e) => Msg::Failed(e),
                    };
                    let last = !matches!(msg, Msg::Frame(_));
                    if tx.send(msg).is_err() || last {
                        return;
                    }
                }
            })
            .map_err(|e| CliError::Internal(format!("cannot start the video reader: {e}")))?;
        Ok(VideoReader {
            info: info.clone(),
            child,
            frames,
            recycled,
            reader: Some(reader),
            stderr,
            read: 0,
            done: false,
        })
    }

    /// The next frame, or `None` after the last one. A stream that ended early (ffmpeg's
    /// errors, or fewer frames than announced) prints a warning and ends; one that gave no
    /// frame at all is an error.
    pub fn next_frame(&mut self) -> Result<Option<T>> {
        if self.done {
            return Ok(None);
        }
        let partial = match self.frames.recv() {
            Ok(Msg::Frame(f)) => {
                self.read += 1;
                return Ok(Some(f));
            }
            Ok(Msg::End { partial }) => partial,
            Ok(Msg::Failed(e)) => return Err(CliError::io("cannot read", &self.info.path, e)),
            Err(_) => true,
        };
        self.done = true;
        self.end(partial)?;
        Ok(None)
    }

    /// Hands a frame back for reuse.
    pub fn recycle(&self, frame: T) {
        let _ = self.recycled.send(frame);
    }

    /// Waits for ffmpeg and judges how the stream ended.
    fn end(&mut self, partial: bool) -> Result<()> {
        // A signal ends ffmpeg too (one process group): no warning about the file then.
        io::check_interrupted()?;
        let status = self
            .child
            .wait()
            .map_err(|e| CliError::io("cannot wait for ffmpeg on", &self.info.path, e))?;
        let log = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if self.read == 0 {
            return Err(CliError::Ffmpeg {
                action: "reading",
                path: self.info.path.clone(),
                status: status.to_string(),
                stderr: tail(&log),
            });
        }
        let short = self.info.announced.is_some_and(|n| self.read < n);
        if partial || short || !status.success() || !log.trim().is_empty() {
            let announced = match self.info.announced {
                Some(n) if n != self.read => format!(" of the {n} its header announces"),
                _ => String::new(),
            };
            let said = tail(&log);
            eprintln!(
                "warning: {} is truncated or damaged: the {} frames that could be read{} were \
                 processed{}",
                self.info.path.display(),
                self.read,
                announced,
                if said.is_empty() {
                    String::new()
                } else {
                    format!(" (ffmpeg: {said})")
                }
            );
        }
        Ok(())
    }
}

impl<T: FrameBuf> Drop for VideoReader<T> {
    fn drop(&mut self) {
        if !self.done {
            // Stopped early (an error elsewhere): end ffmpeg and the reader.
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        // The reader stops at its next send once the receiver is gone.
        let (_, dead) = sync_channel::<Msg<T>>(0);
        drop(std::mem::replace(&mut self.frames, dead));
        if let Some(h) = self.reader.take() {
            let _ = h.join();
        }
        if let Some(h) = self.stderr.take() {
            let _ = h.join();
        }
    }
}

/// A sequence given on the command line: a folder of images or a video file.
#[derive(Debug, Clone)]
pub enum Input {
    /// Images in natural order of their names, all checked to share `header`.
    Folder {
        /// The folder.
        dir: PathBuf,
        /// Its images.
        paths: Vec<PathBuf>,
        /// Their size and depth.
        header: Header,
    },
    /// A video file.
    Video(VideoInfo),
}

impl Input {
    /// Opens `path`: a folder is listed and its headers checked; a file with an image
    /// extension is an error (one image is not a sequence); any other file is probed as a
    /// video.
    pub fn open(path: &Path) -> Result<Self> {
        let meta = match std::fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CliError::InputMissing(path.to_path_buf()))
            }
            Err(e) => return Err(CliError::io("cannot read", path, e)),
        };
        if meta.is_dir() {
            let paths = io::list_images(path)?;
            let header = io::check_headers(&paths)?;
            return Ok(Input::Folder {
                dir: path.to_path_buf(),
                paths,
                header,
            });
        }
        let image = path.extension().and_then(|e| e.to_str()).is_some_and(|e| {
            io::IMAGE_EXTENSIONS
                .iter()
                .any(|x| x.eq_ignore_ascii_case(e))
        });
        if image {
            return Err(CliError::InputNotDir(path.to_path_buf()));
        }
        Ok(Input::Video(probe(path)?))
    }

    /// The path given.
    pub fn path(&self) -> &Path {
        match self {
            Input::Folder { dir, .. } => dir,
            Input::Video(v) => &v.path,
        }
    }

    /// Frames in the sequence (for a video, those that can be read).
    pub fn len(&self) -> usize {
        match self {
            Input::Folder { paths, .. } => paths.len(),
            Input::Video(v) => v.frames,
        }
    }

    /// Whether it has no frames.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Size and depth of its grey frames.
    pub fn header(&self) -> Header {
        match self {
            Input::Folder { header, .. } => *header,
            Input::Video(v) => v.header(),
        }
    }

    /// A video's own frame rate.
    pub fn rate(&self) -> Option<&FrameRate> {
        match self {
            Input::Folder { .. } => None,
            Input::Video(v) => v.rate.as_ref(),
        }
    }

    /// The output file names (`<stem>.png` of each image; `000001.png` ... for a video).
    pub fn output_names(&self, folder: &str) -> Result<Vec<OsString>> {
        match self {
            Input::Folder { paths, .. } => io::output_names(paths, folder),
            Input::Video(v) => Ok((0..v.frames).map(numbered_name).collect()),
        }
    }
}

/// The output name of the frame of 0-based index `index` of a video: `000001.png` for the
/// first (1-based, as the frames of `tracks.txt`).
pub fn numbered_name(index: usize) -> OsString {
    OsString::from(format!("{:06}.png", index + 1))
}

/// The frame rate of a run: `--fps`, else the video's own, else 30.
pub fn frame_rate(fps: Option<f64>, input: &Input) -> Result<FrameRate> {
    match (fps, input.rate()) {
        (Some(f), _) => FrameRate::from_fps(f),
        (None, Some(r)) => Ok(r.clone()),
        (None, None) => FrameRate::from_fps(fluxcore::TrackConfig::REFERENCE_FPS),
    }
}

/// An H.264 video written by an ffmpeg child process from RGB frames, under the temporary
/// name of a [`StagedFile`] until [`finish`](VideoWriter::finish). Frames are written to
/// ffmpeg's input by the caller's thread (the command's writing thread, off the pipeline's).
pub struct VideoWriter {
    path: PathBuf,
    staged: Option<StagedFile>,
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<JoinHandle<String>>,
    frame_bytes: usize,
}

/// FFmpeg's muxer for an output file name.
fn muxer(path: &Path) -> Result<&'static str> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("mp4" | "m4v") => Ok("mp4"),
        Some("mov") => Ok("mov"),
        Some("mkv") => Ok("matroska"),
        Some("avi") => Ok("avi"),
        _ => Err(CliError::Usage(format!(
            "cannot tell the container of {} from its name: use a name ending in .mp4, \
             .mkv, .mov or .avi",
            path.display()
        ))),
    }
}

impl VideoWriter {
    /// Starts the encoder for `width x height` RGB frames at `rate` (odd sizes are padded
    /// by a black column or row: yuv420p needs even ones).
    pub fn create(path: &Path, width: usize, height: usize, rate: &FrameRate) -> Result<Self> {
        let format = muxer(path)?;
        let staged = StagedFile::reserve(path);
        let mut child = command("ffmpeg")
            .args(["-nostdin", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24"])
            .arg("-s")
            .arg(format!("{width}x{height}"))
            .arg("-framerate")
            .arg(&rate.ffmpeg)
            .args(["-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .args(["-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", format])
            .arg(staged.tmp_path())
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| spawn_error("ffmpeg", e))?;
        let stderr = collect_stderr(child.stderr.take());
        let Some(stdin) = child.stdin.take() else {
            return Err(CliError::Internal("ffmpeg's stdin is not piped".into()));
        };
        Ok(VideoWriter {
            path: path.to_path_buf(),
            staged: Some(staged),
            child,
            stdin: Some(stdin),
            stderr,
            frame_bytes: width * height * 3,
        })
    }

    /// Writes one RGB frame (row-major, 3 bytes a pixel) to the encoder.
    pub fn push(&mut self, rgb: &[u8]) -> Result<()> {
        if rgb.len() != self.frame_bytes {
            return Err(CliError::Internal(format!(
                "an overlay frame of {} bytes for a video of {}",
                rgb.len(),
                self.frame_bytes
            )));
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(CliError::Internal("the video writer was closed".into()));
        };
        match stdin.write_all(rgb) {
            Ok(()) => Ok(()),
            // ffmpeg stopped reading: its status and messages say why.
            Err(e) => Err(self
                .close(Some(e))
                .err()
                .unwrap_or_else(|| CliError::Internal("the video writer stopped early".into()))),
        }
    }

    /// Closes ffmpeg's input and waits for it; an error unless everything was written
    /// (`write_error`: a frame that could not be) and ffmpeg exited cleanly.
    fn close(&mut self, write_error: Option<std::io::Error>) -> Result<ExitStatus> {
        let flushed = self.stdin.take().map_or(Ok(()), |mut s| s.flush());
        let written = write_error.map_or(flushed, Err);
        let status = self
            .child
            .wait()
            .map_err(|e| CliError::io("cannot wait for ffmpeg on", &self.path, e))?;
        let log = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        let failed = |reason: String| CliError::Ffmpeg {
            action: "writing",
            path: self.path.clone(),
            status: status.to_string(),
            stderr: if log.trim().is_empty() {
                reason
            } else {
                tail(&log)
            },
        };
        match written {
            _ if !status.success() => Err(failed(String::new())),
            Ok(()) => Ok(status),
            Err(e) => Err(failed(format!("cannot send it the frames: {e}"))),
        }
    }

    /// Ends the video: waits for the encoder and syncs the file; commit the result to
    /// rename it into place.
    pub fn finish(mut self) -> Result<StagedFile> {
        self.close(None)?;
        let staged = self
            .staged
            .take()
            .ok_or_else(|| CliError::Internal("the video was finished twice".into()))?;
        staged.sync()?;
        Ok(staged)
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        if self.staged.is_some() {
            // Not finished (an error elsewhere): stop ffmpeg; the staged file is removed.
            self.stdin = None;
            let _ = self.child.kill();
            let _ = self.child.wait();
            if let Some(h) = self.stderr.take() {
                let _ = h.join();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rates_parse_as_fractions() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let ntsc = FrameRate::parse("30000/1001").ok_or("no frame rate")?;
        assert_eq!(ntsc.ffmpeg, "30000/1001");
        assert!((ntsc.fps - 29.970_03).abs() < 1e-4);
        assert!(FrameRate::parse("0/0").is_none());
        assert!(FrameRate::parse("25").is_none());
        assert_eq!(FrameRate::from_fps(12.5)?.ffmpeg, "12.5");
        assert!(FrameRate::from_fps(f64::NAN).is_err());
        Ok(())
    }

    #[test]
    fn names_depths_containers_and_message_tails(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        assert_eq!(numbered_name(0), "000001.png");
        assert_eq!(numbered_name(999_999), "1000000.png");
        let info = |pix_fmt: &str| VideoInfo {
            path: PathBuf::from("v.mkv"),
            width: 4,
            height: 2,
            pix_fmt: pix_fmt.into(),
            rate: None,
            frames: 1,
            announced: None,
        };
        for (f, d) in [
            ("gray", Depth::Eight),
            ("yuv420p", Depth::Eight),
            ("yuv420p10le", Depth::Eight),
            ("gray16le", Depth::Sixteen),
            ("gray10le", Depth::Sixteen),
        ] {
            assert_eq!(info(f).grey_depth(), d, "{f}");
        }
        assert_eq!(muxer(Path::new("a/b.MKV"))?, "matroska");
        assert!(muxer(Path::new("b.gif")).is_err());
        assert_eq!(tail("a\n\n b \nc\nd\ne\n"), "b | c | d | e");
        Ok(())
    }
}
