//! Typed errors of every stage. Nothing in this crate panics on bad input.

use crate::frame::PixelType;

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong when configuring a stage or feeding it data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A configuration value is out of its allowed range.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// A frame (or array) has no pixels.
    #[error("empty frame: shape {height}x{width} has no pixels")]
    EmptyFrame {
        /// Rows of the offending frame.
        height: usize,
        /// Columns of the offending frame.
        width: usize,
    },
    /// A frame's shape differs from the shape the stream started with.
    #[error(
        "frame shape {got_height}x{got_width} differs from the stream's first frame \
         {expected_height}x{expected_width}; call reset() to start a stream of another size"
    )]
    ShapeMismatch {
        /// Rows of the first frame of the stream.
        expected_height: usize,
        /// Columns of the first frame of the stream.
        expected_width: usize,
        /// Rows of the offending frame.
        got_height: usize,
        /// Columns of the offending frame.
        got_width: usize,
    },
    /// A frame's pixel type differs from the type the stream started with.
    #[error(
        "frame dtype {got} differs from the stream's first frame ({expected}); \
         convert it or call reset() first"
    )]
    DtypeMismatch {
        /// Pixel type of the first frame of the stream.
        expected: PixelType,
        /// Pixel type of the offending frame.
        got: PixelType,
    },
    /// A floating-point frame holds NaN or an infinity.
    #[error("frame holds a non-finite value ({value}) at row {row}, column {col}")]
    NonFinite {
        /// Row of the first non-finite pixel.
        row: usize,
        /// Column of the first non-finite pixel.
        col: usize,
        /// The value found there.
        value: f32,
    },
    /// A floating-point frame holds a value too large to compute with in f32.
    #[error(
        "frame holds {value:e} at row {row}, column {col}, beyond the {limit:e} that float \
         input may reach (its squared derivatives would overflow float32); rescale the input"
    )]
    OutOfRange {
        /// Row of the first such pixel.
        row: usize,
        /// Column of the first such pixel.
        col: usize,
        /// The value found there.
        value: f32,
        /// The largest magnitude accepted.
        limit: f32,
    },
    /// A video (a stack of frames) holds no frames.
    #[error("the video has no frames (shape {frames}x{height}x{width})")]
    EmptyVideo {
        /// Frames in the video (0).
        frames: usize,
        /// Its height.
        height: usize,
        /// Its width.
        width: usize,
    },
    /// Two inputs that must have the same size (IR and colour frame, frame and mask) do not.
    #[error(
        "{what} is {got_height}x{got_width} but the IR frame is {expected_height}x{expected_width}; \
         the IR and colour frames (and the motion mask) must be registered to the same size"
    )]
    SizeMismatch {
        /// What has the wrong size.
        what: &'static str,
        /// Rows of the IR frame.
        expected_height: usize,
        /// Columns of the IR frame.
        expected_width: usize,
        /// Rows of the offending input.
        got_height: usize,
        /// Columns of the offending input.
        got_width: usize,
    },
    /// A colour frame was given for some frames of a stream and not for others.
    #[error(
        "frame {frame} {}; give an RGB frame with every IR frame or with none \
         (call reset() to start a stream of the other kind)",
        if *with_rgb { "has no RGB frame but the stream started with RGB" } else { "has an RGB frame but the stream started without one" }
    )]
    Modality {
        /// 0-based index of the offending frame in the stream.
        frame: u64,
        /// Whether the stream started with RGB frames.
        with_rgb: bool,
    },
    /// Two arrays a function pairs up (an input and its output, or two inputs) differ in
    /// shape.
    #[error(
        "{what} is {got_height}x{got_width} but the input is {expected_height}x{expected_width}; \
         they must have the same shape"
    )]
    ArrayShape {
        /// What has the wrong shape.
        what: &'static str,
        /// Rows of the input.
        expected_height: usize,
        /// Columns of the input.
        expected_width: usize,
        /// Rows of the offending array.
        got_height: usize,
        /// Columns of the offending array.
        got_width: usize,
    },
    /// A homography (a matrix given or read from text) cannot be used: wrong count of
    /// numbers, a non-finite value, or a singular matrix.
    #[error("invalid homography: {0}")]
    Homography(String),
    /// Point pairs that do not determine a homography: fewer than 4, duplicated, or
    /// collinear (the message says which).
    #[error("cannot estimate a homography: {0}")]
    DegeneratePoints(String),
    /// A region-of-interest mask has another size than the IR frames.
    #[error(
        "the ROI mask is {got_height}x{got_width} (height x width) but the IR frames are \
         {expected_height}x{expected_width}; give a mask of the IR frames' size"
    )]
    RoiSize {
        /// Rows of the IR frames.
        expected_height: usize,
        /// Columns of the IR frames.
        expected_width: usize,
        /// Rows of the mask.
        got_height: usize,
        /// Columns of the mask.
        got_width: usize,
    },
    /// A region-of-interest mask watches no pixel.
    #[error(
        "the ROI mask ({height}x{width}) watches no pixel; nonzero pixels are the ones \
         watched"
    )]
    EmptyRoi {
        /// Rows of the mask.
        height: usize,
        /// Columns of the mask.
        width: usize,
    },
    /// An output buffer given to [`FluxTensor::push_into`](crate::FluxTensor::push_into) does
    /// not hold one value per pixel of the frame.
    #[error("the output {what} holds {got} values but the frame has {expected} pixels")]
    OutputSize {
        /// Which output.
        what: &'static str,
        /// Pixels of the frame.
        expected: usize,
        /// Values the buffer holds.
        got: usize,
    },
}
