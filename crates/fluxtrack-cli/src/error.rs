//! The CLI's error type: every failure is a message naming the problem and the file.

use std::path::PathBuf;

/// Result alias of the CLI.
pub type Result<T> = std::result::Result<T, CliError>;

/// Everything the CLI reports to the user (printed as `error: <message>`, exit code 1).
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The input folder does not exist.
    #[error("input folder {} does not exist", .0.display())]
    InputMissing(PathBuf),
    /// The input path is a single image, not a folder of images nor a video.
    #[error("input {} is not a folder of images nor a video file", .0.display())]
    InputNotDir(PathBuf),
    /// The input folder holds no image with a known extension.
    #[error(
        "no images in {}: expected files ending in .png, .bmp, .jpg, .jpeg, .tif or .tiff",
        .0.display()
    )]
    NoImages(PathBuf),
    /// A file or folder could not be read, written, created or renamed.
    #[error("{action} {}: {source}", .path.display())]
    Io {
        /// What was being done ("cannot read", "cannot create" ...).
        action: &'static str,
        /// The file or folder concerned.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("cannot decode {}: {source}", .path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        source: image::ImageError,
    },
    /// An image could not be encoded or written.
    #[error("cannot write {}: {source}", .path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        source: image::ImageError,
    },
    /// A frame's size differs from the first frame's.
    #[error(
        "{} is {got_width}x{got_height} (width x height) but the first frame {} is \
         {width}x{height}; all frames must have the same size",
        .path.display(), .first.display()
    )]
    SizeMismatch {
        /// The offending file.
        path: PathBuf,
        /// The first file of the sequence.
        first: PathBuf,
        /// Width of the first frame.
        width: u32,
        /// Height of the first frame.
        height: u32,
        /// Width of the offending frame.
        got_width: u32,
        /// Height of the offending frame.
        got_height: u32,
    },
    /// A frame's bit depth differs from the first frame's.
    #[error(
        "{} is {got}-bit ({got_width}x{got_height}) but the first frame {} is {expected}-bit \
         ({width}x{height}); all frames must have the same bit depth",
        .path.display(), .first.display()
    )]
    DepthMismatch {
        /// The offending file.
        path: PathBuf,
        /// The first file of the sequence.
        first: PathBuf,
        /// Bits per sample of the first frame.
        expected: u32,
        /// Bits per sample of the offending frame.
        got: u32,
        /// Width of the first frame.
        width: u32,
        /// Height of the first frame.
        height: u32,
        /// Width of the offending frame.
        got_width: u32,
        /// Height of the offending frame.
        got_height: u32,
    },
    /// A pixel format other than 8- or 16-bit integer samples.
    #[error(
        "{} has pixel format {format}, which is not supported: expected 8- or 16-bit \
         grey or colour",
        .path.display()
    )]
    UnsupportedPixel {
        /// The file.
        path: PathBuf,
        /// The pixel format found.
        format: String,
    },
    /// Two inputs would write the same output file.
    #[error(
        "{} and {} would both write {}; rename one of them",
        .first.display(), .second.display(), .output
    )]
    StemClash {
        /// The first input with that stem.
        first: PathBuf,
        /// The second input with that stem.
        second: PathBuf,
        /// The output file name both map to.
        output: String,
    },
    /// The output folder is, contains or is inside an input folder.
    #[error(
        "output folder {} overlaps the input {} (it is, contains or is inside it, after \
         resolving links): choose an output folder outside every input",
        .out.display(),
        .input.display()
    )]
    OutputOverlapsInput {
        /// The output folder given.
        out: PathBuf,
        /// The input it overlaps.
        input: PathBuf,
    },

    /// `ffmpeg` or `ffprobe` is not installed (or not on PATH).
    #[error(
        "{program} not found: reading and writing video files needs FFmpeg; install it \
         (e.g. `apt-get install ffmpeg`) so that ffmpeg and ffprobe are on PATH, or give \
         folders of images"
    )]
    FfmpegMissing {
        /// `ffmpeg` or `ffprobe`.
        program: &'static str,
    },
    /// ffprobe or ffmpeg cannot read a video file at all.
    #[error("cannot read the video {}: {message}", .path.display())]
    VideoUnreadable {
        /// The file.
        path: PathBuf,
        /// FFmpeg's explanation.
        message: String,
    },
    /// A media file without a video stream.
    #[error("{} holds no video stream", .0.display())]
    NoVideoStream(PathBuf),
    /// IR and RGB inputs with different frame counts.
    #[error(
        "{} holds {ir_frames} frames but {} holds {rgb_frames}; IR and RGB frames are \
         paired in order, so the counts must agree",
        .ir.display(), .rgb.display()
    )]
    CountMismatch {
        /// The IR input.
        ir: PathBuf,
        /// Its frames.
        ir_frames: usize,
        /// The RGB input.
        rgb: PathBuf,
        /// Its frames.
        rgb_frames: usize,
    },
    /// An ffmpeg run (decoding or encoding) failed.
    #[error("ffmpeg failed {action} {} ({status}): {stderr}", .path.display())]
    Ffmpeg {
        /// "reading", "writing".
        action: &'static str,
        /// The video file.
        path: PathBuf,
        /// Its exit status.
        status: String,
        /// The last lines it printed.
        stderr: String,
    },

    /// SIGINT, SIGTERM or SIGHUP arrived during the run.
    #[error("interrupted by a signal; nothing was published")]
    Interrupted,

    /// The output path exists and is not a folder.
    #[error("output {} exists and is not a folder", .0.display())]
    OutNotDir(PathBuf),
    /// The TOML configuration file is unreadable or invalid.
    #[error("config file {}: {message}", .path.display())]
    ConfigFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// An input file (point pairs, a homography, a ROI mask) does not hold what it must.
    #[error("{}: {message}", .path.display())]
    InputFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A bad command-line value that clap cannot check by itself.
    #[error("{0}")]
    Usage(String),
    /// The thread pool could not be built.
    #[error("cannot start {threads} threads: {message}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// Why it failed.
        message: String,
    },
    /// The detector rejected its configuration or a frame.
    #[error(transparent)]
    Flux(#[from] fluxcore::Error),
    /// A bug: a worker thread died or results went missing.
    #[error("internal error: {0}")]
    Internal(String),
}

impl CliError {
    /// Wraps an I/O error with what was being done and the path.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        CliError::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
