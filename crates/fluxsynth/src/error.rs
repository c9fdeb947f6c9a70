//! Why [`scene`](crate::scene) refuses its arguments.

use crate::{SceneName, MAX_PIXELS, MAX_SIDE, MIN_HEIGHT, MIN_WIDTH};

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Bad arguments of the generator. Nothing in this crate panics on bad input.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Error {
    /// No frames were asked for.
    #[error("n_frames must be at least 1")]
    NoFrames,
    /// The frame is smaller than [`MIN_WIDTH`] x [`MIN_HEIGHT`].
    #[error(
        "frame size {width}x{height} (width x height) is too small: the scenes need at \
         least {MIN_WIDTH}x{MIN_HEIGHT}"
    )]
    TooSmall {
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
    },
    /// A side of the frame is over [`MAX_SIDE`].
    #[error(
        "frame size {width}x{height} (width x height) is too large: at most {MAX_SIDE} \
         per side"
    )]
    TooLarge {
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
    },
    /// The sequence has more than [`MAX_PIXELS`] pixels.
    #[error(
        "{n_frames} frames of {width}x{height} is more than the generator's limit of \
         {MAX_PIXELS} pixels (about {} GB of output); ask for fewer frames",
        MAX_PIXELS * 9 / 1_000_000_000
    )]
    TooManyPixels {
        /// Frames asked for.
        n_frames: usize,
        /// Columns asked for.
        width: usize,
        /// Rows asked for.
        height: usize,
    },
    /// A scene name that [`SceneName`] does not know.
    #[error("unknown scene {name:?}; the scenes are: {}", SceneName::names())]
    UnknownScene {
        /// The name given.
        name: String,
    },
}
