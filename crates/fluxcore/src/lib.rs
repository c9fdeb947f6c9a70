//! `fluxcore`: moving-object detection, segmentation and tracking for registered infrared and
//! visible video from stationary cameras, after Bunyak, Palaniappan, Nath and Seetharaman,
//! "Flux Tensor Constrained Geodesic Active Contours with Sensor Fusion for Persistent Object
//! Tracking", J. Multimedia 2(4), 2007. Section and equation numbers in the docs are the
//! paper's.
//!
//! Stages are plain types with a serde config whose `Default` holds the recommended values
//! and whose `paper()` (or [`Preset::Paper`]) the paper's. They
//! take borrowed [`ndarray`] views and never set the global rayon pool: run them inside
//! `ThreadPool::install` to choose the thread count.
#![deny(missing_docs)]

pub mod aligned;
mod auto_value;
pub mod edges;
pub mod error;
pub mod filters;
pub mod flux;
pub mod frame;
pub mod levelset;
pub mod morphology;
pub mod motion;
pub mod pipeline;
pub mod register;
pub mod scale;
pub mod segment;
pub mod shape;
#[cfg(test)]
mod test_noise;
pub mod track;

pub use edges::{ColorEdge, EdgeConfig, EdgeIndicators, EdgeMaps, Fusion};
pub use error::{Error, Result};
pub use flux::{FluxConfig, FluxFrame, FluxFrameRef, FluxTensor, Threshold};
pub use frame::{ColorView, FrameView, OwnedColor, OwnedFrame, Pixel, PixelType, Pixels, Rect};
pub use levelset::ContourConfig;
pub use motion::{ColorMotion, IrFrame, MotionConfig, MotionSource};
pub use pipeline::{
    FrameOutput, MotionStats, OwnedFrameOutput, Pipeline, PipelineConfig, Preset, StageTimes,
};
pub use register::{estimate_homography, Estimate, Homography};
pub use scale::ObjectScale;
pub use segment::{SegmentConfig, SegmentStats, Segmenter, StageConfig};
pub use shape::SplitConfig;
pub use track::{
    Event, EventKind, ObjectTracker, Retained, TrackConfig, TrackedObject, TrackingSummary,
    Trajectory,
};
