//! How large objects are in the frames, relative to the scale the defaults are given for.
//!
//! The defaults hold pixel values for 320x240 frames (people about 36 x 12 pixels). Some of
//! them measure objects, and follow their size: the least areas of a motion blob, of a
//! segmented region, of a shape split's part and of a track (times `s^2`), and the edge
//! indicators' smoothing (times `s`, never above the value given: it also suppresses the
//! sensor's per-pixel noise, which does not grow with the objects). The others are
//! pixel-level: the flux tensor's windows and closing, the contours' band and step, the
//! Kalman filter's noise, gates and margins; they are kept. `docs/design.md` has the
//! measurements behind the split, on 160x120 to 1920x1080.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::auto_value::{self, AutoOrNumber};
use crate::error::{Error, Result};

/// The frame size the defaults are given for, `(height, width)`.
pub const REFERENCE_SIZE: (usize, usize) = (240, 320);

/// The object scale of a [`PipelineConfig`](crate::PipelineConfig): the factor between the
/// objects' size in pixels and their size at the defaults' reference (320x240).
///
/// ```rust
/// use fluxcore::ObjectScale;
///
/// assert_eq!("auto".parse::<ObjectScale>()?, ObjectScale::Auto);
/// assert_eq!(ObjectScale::Auto.resolve((480, 640)), 2.0);
/// assert_eq!(ObjectScale::Auto.resolve((120, 160)), 0.5);
/// assert_eq!(ObjectScale::Fixed(1.5).resolve((480, 640)), 1.5);
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ObjectScale {
    /// From the frame size: `sqrt(H * W / (240 * 320))`, for a camera that sees people at
    /// about the reference's share of the frame.
    #[default]
    Auto,
    /// A fixed factor: 1 uses the values as given, in pixels.
    Fixed(f64),
}

impl ObjectScale {
    /// Largest fixed factor.
    pub const MAX: f64 = 100.0;

    /// Checks a fixed factor (finite, in `(0, MAX]`).
    ///
    /// # Errors
    /// [`Error::Config`] naming `object_scale`.
    pub fn validate(&self) -> Result<()> {
        match *self {
            ObjectScale::Fixed(s) if !(s.is_finite() && s > 0.0 && s <= Self::MAX) => {
                Err(Error::Config(format!(
                    "object_scale must be \"auto\" or a number in (0, {}], got {s}",
                    Self::MAX
                )))
            }
            _ => Ok(()),
        }
    }

    /// The factor for frames of `(height, width)` pixels.
    pub fn resolve(&self, (h, w): (usize, usize)) -> f64 {
        match *self {
            ObjectScale::Fixed(s) => s,
            ObjectScale::Auto => {
                let (rh, rw) = REFERENCE_SIZE;
                ((h as f64 * w as f64) / (rh as f64 * rw as f64)).sqrt()
            }
        }
    }
}

/// `area` (pixels) at object scale `s`; a nonzero area stays at least one pixel.
pub(crate) fn scaled_area(area: usize, s: f64) -> usize {
    if area == 0 {
        return 0;
    }
    ((area as f64 * s * s).round() as usize).max(1)
}

impl fmt::Display for ObjectScale {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ObjectScale::Auto => f.write_str("auto"),
            ObjectScale::Fixed(s) => write!(f, "{s}"),
        }
    }
}

impl std::str::FromStr for ObjectScale {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(ObjectScale::Auto);
        }
        let v: f64 = s.parse().map_err(|_| {
            Error::Config(format!(
                "object_scale must be \"auto\" or a number, got {s:?}"
            ))
        })?;
        let scale = ObjectScale::Fixed(v);
        scale.validate()?;
        Ok(scale)
    }
}

impl Serialize for ObjectScale {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match *self {
            ObjectScale::Auto => s.serialize_str("auto"),
            ObjectScale::Fixed(v) => s.serialize_f64(v),
        }
    }
}

impl<'de> Deserialize<'de> for ObjectScale {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        auto_value::deserialize(d)
    }
}

impl AutoOrNumber for ObjectScale {
    const EXPECTING: &'static str = "\"auto\" or a number > 0";

    fn fixed(v: f64) -> Result<Self> {
        let scale = ObjectScale::Fixed(v);
        scale.validate()?;
        Ok(scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_follows_the_frame_area() {
        assert_eq!(ObjectScale::Auto.resolve((240, 320)), 1.0);
        assert_eq!(ObjectScale::Auto.resolve((960, 1280)), 4.0);
        // A portrait frame of the reference's area is at the reference's scale.
        assert_eq!(ObjectScale::Auto.resolve((320, 240)), 1.0);
    }

    #[test]
    fn areas_scale_with_the_square_and_stay_nonzero() {
        assert_eq!(scaled_area(20, 2.0), 80);
        assert_eq!(scaled_area(20, 0.5), 5);
        assert_eq!(scaled_area(20, 0.01), 1);
        assert_eq!(scaled_area(0, 3.0), 0);
    }

    #[test]
    fn bad_factors_are_errors_that_name_the_option(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        for s in ["0", "-1", "nan", "inf", "1000", "big"] {
            let err = s.parse::<ObjectScale>().unwrap_err().to_string();
            assert!(err.contains("object_scale"), "{s}: {err}");
        }
        assert_eq!("2".parse::<ObjectScale>()?, ObjectScale::Fixed(2.0));
        Ok(())
    }
}
