//! Borrowed input frames of the accepted pixel types.

use ndarray::ArrayView2;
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
