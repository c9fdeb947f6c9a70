//! Borrowed input frames of the accepted pixel types.

use ndarray::{ArrayView2, ArrayView3};
use std::fmt;

use crate::error::{Error, Result};

/// Pixel type of an input frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PixelType {
    /// 8-bit unsigned (ordinary cameras, most thermal video).
    U8,
    /// 16-bit unsigned (radiometric thermal cameras).
    U16,
    /// 32-bit float, processed in its own units.
    F32,
}

impl PixelType {
    /// Bytes per value.
    pub fn bytes(self) -> usize {
        match self {
            PixelType::U8 => 1,
            PixelType::U16 => 2,
            PixelType::F32 => 4,
        }
    }
}

impl fmt::Display for PixelType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            PixelType::U8 => "uint8",
            PixelType::U16 => "uint16",
            PixelType::F32 => "float32",
        })
    }
}

/// A borrowed `H x W` frame of one of the accepted pixel types (row-major, x = column).
#[derive(Debug, Clone, Copy)]
pub enum FrameView<'a> {
    /// 8-bit frame.
    U8(ArrayView2<'a, u8>),
    /// 16-bit frame.
    U16(ArrayView2<'a, u16>),
    /// Float frame; must be finite.
    F32(ArrayView2<'a, f32>),
}

impl<'a> FrameView<'a> {
    /// Whether the pixels are one row-major block (then the detector reads them in place).
    pub fn is_contiguous(&self) -> bool {
        match self {
            FrameView::U8(a) => a.is_standard_layout(),
            FrameView::U16(a) => a.is_standard_layout(),
            FrameView::F32(a) => a.is_standard_layout(),
        }
    }

    /// `(height, width)` of the frame.
    pub fn dim(&self) -> (usize, usize) {
        match self {
            FrameView::U8(a) => a.dim(),
            FrameView::U16(a) => a.dim(),
            FrameView::F32(a) => a.dim(),
        }
    }

    /// Pixel type of the frame.
    pub fn pixel_type(&self) -> PixelType {
        match self {
            FrameView::U8(_) => PixelType::U8,
            FrameView::U16(_) => PixelType::U16,
            FrameView::F32(_) => PixelType::F32,
        }
    }

    /// The pixel at row `y`, column `x` as f32 (panics out of bounds, as indexing does).
    #[inline]
    pub fn value(&self, y: usize, x: usize) -> f32 {
        match self {
            FrameView::U8(a) => f32::from(a[(y, x)]),
            FrameView::U16(a) => f32::from(a[(y, x)]),
            FrameView::F32(a) => a[(y, x)],
        }
    }

    /// Checks that the frame is non-empty and, for floats, finite.
    pub fn validate(&self) -> Result<()> {
        let (height, width) = self.dim();
        if height == 0 || width == 0 {
            return Err(Error::EmptyFrame { height, width });
        }
        if let FrameView::F32(a) = self {
            // Fast path first: a whole-frame `all` vectorises; locate the culprit only on failure.
            if !a.iter().all(|v| v.is_finite()) {
                if let Some(((row, col), &value)) = a.indexed_iter().find(|(_, v)| !v.is_finite()) {
                    return Err(Error::NonFinite { row, col, value });
                }
            }
        }
        Ok(())
    }
}

/// A borrowed `H x W x 3` colour frame (channels in RGB order, not OpenCV's BGR) of one of the
/// accepted pixel types.
#[derive(Debug, Clone, Copy)]
pub enum ColorView<'a> {
    /// 8 bits per channel.
    U8(ArrayView3<'a, u8>),
    /// 16 bits per channel.
    U16(ArrayView3<'a, u16>),
    /// Float channels; must be finite.
    F32(ArrayView3<'a, f32>),
}

impl<'a> ColorView<'a> {
    /// `(height, width)` of the frame.
    pub fn dim(&self) -> (usize, usize) {
        let (h, w, _) = match self {
            ColorView::U8(a) => a.dim(),
            ColorView::U16(a) => a.dim(),
            ColorView::F32(a) => a.dim(),
        };
        (h, w)
    }

    /// Pixel type of the frame.
    pub fn pixel_type(&self) -> PixelType {
        match self {
            ColorView::U8(_) => PixelType::U8,
            ColorView::U16(_) => PixelType::U16,
            ColorView::F32(_) => PixelType::F32,
        }
    }

    /// The (R, G, B) pixel at row `y`, column `x` as f32 (panics out of bounds).
    #[inline]
    pub fn value(&self, y: usize, x: usize) -> [f32; 3] {
        match self {
            ColorView::U8(a) => [0, 1, 2].map(|c| f32::from(a[(y, x, c)])),
            ColorView::U16(a) => [0, 1, 2].map(|c| f32::from(a[(y, x, c)])),
            ColorView::F32(a) => [0, 1, 2].map(|c| a[(y, x, c)]),
        }
    }

    /// Checks that the frame is non-empty with 3 channels and, for floats, finite.
    pub fn validate(&self) -> Result<()> {
        let (height, width, channels) = match self {
            ColorView::U8(a) => a.dim(),
            ColorView::U16(a) => a.dim(),
            ColorView::F32(a) => a.dim(),
        };
        if height == 0 || width == 0 {
            return Err(Error::EmptyFrame { height, width });
        }
        if channels != 3 {
            return Err(Error::Config(format!(
                "a colour frame must have 3 channels (RGB), got {channels}"
            )));
        }
        if let ColorView::F32(a) = self {
            if !a.iter().all(|v| v.is_finite()) {
                if let Some(((row, col, _), &value)) =
                    a.indexed_iter().find(|(_, v)| !v.is_finite())
                {
                    return Err(Error::NonFinite { row, col, value });
                }
            }
        }
        Ok(())
    }
}

/// An axis-aligned pixel rectangle: rows `y0..y1`, columns `x0..x1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Rect {
    /// First row.
    pub y0: usize,
    /// First column.
    pub x0: usize,
    /// One past the last row.
    pub y1: usize,
    /// One past the last column.
    pub x1: usize,
}

impl Rect {
    /// The whole `height x width` image.
    pub fn full(height: usize, width: usize) -> Self {
        Rect {
            y0: 0,
            x0: 0,
            y1: height,
            x1: width,
        }
    }

    /// Rows in the rectangle.
    pub fn height(&self) -> usize {
        self.y1 - self.y0
    }

    /// Columns in the rectangle.
    pub fn width(&self) -> usize {
        self.x1 - self.x0
    }

    /// Pixels in the rectangle.
    pub fn area(&self) -> usize {
        self.height() * self.width()
    }

    /// The rectangle grown by `by` pixels on every side, clipped to a `height x width` image.
    pub fn expand_clipped(&self, by: usize, height: usize, width: usize) -> Self {
        Rect {
            y0: self.y0.saturating_sub(by),
            x0: self.x0.saturating_sub(by),
            y1: (self.y1 + by).min(height),
            x1: (self.x1 + by).min(width),
        }
    }
}

/// Conversion of an accepted pixel type to the f32 used by every computation.
pub trait Pixel: Copy + Send + Sync {
    /// The value as f32.
    fn to_f32(self) -> f32;
}

impl Pixel for u8 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}

impl Pixel for u16 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}

impl Pixel for f32 {
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
}
