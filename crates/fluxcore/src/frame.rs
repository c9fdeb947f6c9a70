//! Frames of the accepted pixel types (u8, u16, f32): one enum, [`Pixels`], generic over
//! what holds the pixels (a [`Storage`] family: borrowed or owned `ndarray` arrays of any
//! dimension, the detector's FIFOs, numpy arrays in the bindings), and one dispatch,
//! [`dispatch!`](crate::dispatch), so that code over the pixel type is written once, for
//! `T: Pixel`.
//!
//! The usual instances have their own names: [`FrameView`] (`H x W`), [`ColorView`]
//! (`H x W x 3`), [`OwnedFrame`], [`OwnedColor`] and [`VideoView`] (`T x H x W`). Their
//! variants are written as before: `FrameView::U8(a.view())`.

use std::fmt;
use std::marker::PhantomData;

use ndarray::{Array, ArrayView, ArrayView3, Axis, Dimension, IntoDimension, Ix2, Ix3};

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

mod sealed {
    /// Only the three accepted types are pixels: [`Pixels`](super::Pixels) has a variant
    /// for each and no other.
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
    impl Sealed for f32 {}
}

/// One of the accepted pixel types (u8, u16, f32; sealed), the parameter of generic code
/// dispatched by [`dispatch!`](crate::dispatch).
pub trait Pixel:
    sealed::Sealed + bytemuck::Pod + Into<f32> + Send + Sync + fmt::Debug + 'static
{
    /// The [`PixelType`] tag of `Self`.
    const TYPE: PixelType;

    /// The value as f32.
    fn to_f32(self) -> f32;

    /// Wraps a storage of `Self` pixels in the matching variant of [`Pixels`].
    fn wrap<S: Storage + StorageOf<Self>>(inner: Store<S, Self>) -> Pixels<S>;
}

impl Pixel for u8 {
    const TYPE: PixelType = PixelType::U8;

    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }

    fn wrap<S: Storage + StorageOf<u8>>(inner: Store<S, u8>) -> Pixels<S> {
        Pixels::U8(inner)
    }
}

impl Pixel for u16 {
    const TYPE: PixelType = PixelType::U16;

    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }

    fn wrap<S: Storage + StorageOf<u16>>(inner: Store<S, u16>) -> Pixels<S> {
        Pixels::U16(inner)
    }
}

impl Pixel for f32 {
    const TYPE: PixelType = PixelType::F32;

    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }

    fn wrap<S: Storage + StorageOf<f32>>(inner: Store<S, f32>) -> Pixels<S> {
        Pixels::F32(inner)
    }
}

/// What a storage family `Self` holds pixels of type `T` in (e.g. an `ArrayView2<'a, T>`
/// for [`View<'a, Ix2>`](View)). One trait per pixel type rather than a generic associated
/// type, so that a family may name a type with bounds of its own (the bindings' numpy
/// borrows need `T: numpy::Element`).
pub trait StorageOf<T: Pixel> {
    /// The storage of `T` pixels.
    type Of;
}

/// A storage family: one storage per accepted pixel type.
pub trait Storage: StorageOf<u8> + StorageOf<u16> + StorageOf<f32> {}

impl<S: StorageOf<u8> + StorageOf<u16> + StorageOf<f32>> Storage for S {}

/// The storage of `T` pixels in the family `S`.
pub type Store<S, T> = <S as StorageOf<T>>::Of;

/// Pixels of one of the accepted types, held as the storage family `S` says.
///
/// Generic code over the type is written once with [`dispatch!`](crate::dispatch).
pub enum Pixels<S: Storage> {
    /// 8-bit unsigned (ordinary cameras, most thermal video).
    U8(Store<S, u8>),
    /// 16-bit unsigned (radiometric thermal cameras).
    U16(Store<S, u16>),
    /// 32-bit float; must be finite.
    F32(Store<S, f32>),
}

/// Runs code written once over the pixel type on a [`Pixels`] value.
///
/// * `dispatch!(value, a => body)`: `body` with `a` bound to the storage, whichever the
///   variant (`body` is compiled once per pixel type).
/// * `dispatch!(map value, a => body)`: the same, with `body`'s result wrapped in the
///   value's own variant (a `Pixels` of another storage).
/// * `dispatch!(zip (x, y), (a, b) => body, else other)`: `body` when both values hold
///   the same pixel type, `other` when they differ.
///
/// ```
/// use fluxcore::{dispatch, FrameView};
/// let a = ndarray::Array2::<u16>::zeros((2, 3));
/// let frame = FrameView::U16(a.view());
/// assert_eq!(dispatch!(frame, v => v.len()), 6);
/// ```
#[macro_export]
macro_rules! dispatch {
    (map $value:expr, $a:pat => $body:expr) => {
        match $value {
            $crate::frame::Pixels::U8($a) => $crate::frame::Pixels::U8($body),
            $crate::frame::Pixels::U16($a) => $crate::frame::Pixels::U16($body),
            $crate::frame::Pixels::F32($a) => $crate::frame::Pixels::F32($body),
        }
    };
    (zip ($x:expr, $y:expr), ($a:pat, $b:pat) => $body:expr, else $other:expr) => {
        match ($x, $y) {
            ($crate::frame::Pixels::U8($a), $crate::frame::Pixels::U8($b)) => $body,
            ($crate::frame::Pixels::U16($a), $crate::frame::Pixels::U16($b)) => $body,
            ($crate::frame::Pixels::F32($a), $crate::frame::Pixels::F32($b)) => $body,
            #[allow(unreachable_patterns)]
            _ => $other,
        }
    };
    ($value:expr, $a:pat => $body:expr) => {
        match $value {
            $crate::frame::Pixels::U8($a) => $body,
            $crate::frame::Pixels::U16($a) => $body,
            $crate::frame::Pixels::F32($a) => $body,
        }
    };
}

impl<S: Storage> Pixels<S> {
    /// Pixel type of the value.
    pub fn pixel_type(&self) -> PixelType {
        match self {
            Pixels::U8(_) => PixelType::U8,
            Pixels::U16(_) => PixelType::U16,
            Pixels::F32(_) => PixelType::F32,
        }
    }
}

impl<S: Storage> Clone for Pixels<S>
where
    Store<S, u8>: Clone,
    Store<S, u16>: Clone,
    Store<S, f32>: Clone,
{
    fn clone(&self) -> Self {
        dispatch!(map self, a => a.clone())
    }
}

impl<S: Storage> Copy for Pixels<S>
where
    Store<S, u8>: Copy,
    Store<S, u16>: Copy,
    Store<S, f32>: Copy,
{
}

impl<S: Storage> fmt::Debug for Pixels<S>
where
    Store<S, u8>: fmt::Debug,
    Store<S, u16>: fmt::Debug,
    Store<S, f32>: fmt::Debug,
{
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Pixels::U8(_) => "U8",
            Pixels::U16(_) => "U16",
            Pixels::F32(_) => "F32",
        };
        dispatch!(self, a => f.debug_tuple(name).field(a).finish())
    }
}

/// Borrowed `ndarray` views of dimension `D`: `ArrayView<'a, T, D>`.
#[derive(Debug, Clone, Copy)]
pub struct View<'a, D>(PhantomData<&'a D>);

impl<'a, D: Dimension, T: Pixel> StorageOf<T> for View<'a, D> {
    type Of = ArrayView<'a, T, D>;
}

/// Owned `ndarray` arrays of dimension `D`: `Array<T, D>`.
#[derive(Debug, Clone, Copy)]
pub struct Owned<D>(PhantomData<D>);

impl<D: Dimension, T: Pixel> StorageOf<T> for Owned<D> {
    type Of = Array<T, D>;
}

/// Borrowed `T x H x W` videos, `ArrayView3`: a family of its own, so that a video and a
/// colour frame (both 3-D) are different types with their own `dim`.
#[derive(Debug, Clone, Copy)]
pub struct Video<'a>(PhantomData<&'a ()>);

impl<'a, T: Pixel> StorageOf<T> for Video<'a> {
    type Of = ArrayView3<'a, T>;
}

/// A borrowed `H x W` frame of one of the accepted pixel types (row-major, x = column).
pub type FrameView<'a> = Pixels<View<'a, Ix2>>;

/// A borrowed `H x W x 3` colour frame (channels in RGB order, not OpenCV's BGR) of one of the
/// accepted pixel types.
pub type ColorView<'a> = Pixels<View<'a, Ix3>>;

/// An owned `H x W` frame of one of the accepted pixel types.
pub type OwnedFrame = Pixels<Owned<Ix2>>;

/// An owned `H x W x 3` colour frame of one of the accepted pixel types.
pub type OwnedColor = Pixels<Owned<Ix3>>;

/// A borrowed `T x H x W` video of one of the accepted pixel types.
pub type VideoView<'a> = Pixels<Video<'a>>;

/// The largest magnitude a float input pixel may have. The stages square and multiply
/// derivatives of the input (the flux tensor's energies, the colour structure tensor's
/// determinant, a fourth power of the gradient), which overflow f32 well below its maximum;
/// 1e8 leaves them all finite, and real sensor units (grey levels, counts, kelvin,
/// radiance) stay far below it.
pub const FLOAT_INPUT_LIMIT: f32 = 1e8;

/// The first non-finite value, or the first beyond [`FLOAT_INPUT_LIMIT`], of a float array.
fn check_finite<D: Dimension>(a: &ArrayView<'_, f32, D>) -> Result<()> {
    // Fast path first: a whole-array `all` vectorises (NaN fails the comparison too);
    // locate the culprit only on failure.
    let in_range = |v: &f32| v.abs() <= FLOAT_INPUT_LIMIT;
    if !a.iter().all(in_range) {
        if let Some((idx, &value)) = a.indexed_iter().find(|(_, v)| !in_range(v)) {
            let idx = idx.into_dimension();
            let (row, col) = (idx[0], idx[1]);
            return Err(if value.is_finite() {
                Error::OutOfRange {
                    row,
                    col,
                    value,
                    limit: FLOAT_INPUT_LIMIT,
                }
            } else {
                Error::NonFinite { row, col, value }
            });
        }
    }
    Ok(())
}

impl<'a, D: Dimension> Pixels<View<'a, D>> {
    /// Whether the pixels are one row-major block (then the detector reads them in place).
    pub fn is_contiguous(&self) -> bool {
        dispatch!(self, a => a.is_standard_layout())
    }

    /// A copy of the pixels.
    pub fn to_owned(&self) -> Pixels<Owned<D>> {
        dispatch!(map self, a => a.to_owned())
    }
}

impl<D: Dimension> Pixels<Owned<D>> {
    /// Borrows the pixels.
    pub fn view(&self) -> Pixels<View<'_, D>> {
        dispatch!(map self, a => a.view())
    }

    /// Copies `v` into `slot`, reusing the buffer when type and size agree.
    pub fn store(slot: &mut Option<Self>, v: Pixels<View<'_, D>>) {
        if let Some(owned) = slot.as_mut() {
            let reused = dispatch!(zip (owned, &v), (a, b) => {
                let same = a.dim() == b.dim();
                if same {
                    a.assign(b);
                }
                same
            }, else false);
            if reused {
                return;
            }
        }
        *slot = Some(v.to_owned());
    }
}

impl<'a> FrameView<'a> {
    /// `(height, width)` of the frame.
    pub fn dim(&self) -> (usize, usize) {
        dispatch!(self, a => a.dim())
    }

    /// The pixel at row `y`, column `x` as f32 (panics out of bounds, as indexing does).
    #[inline]
    pub fn value(&self, y: usize, x: usize) -> f32 {
        dispatch!(self, a => a[(y, x)].to_f32())
    }

    /// Checks that the frame is non-empty and, for floats, finite and within
    /// [`FLOAT_INPUT_LIMIT`].
    pub fn validate(&self) -> Result<()> {
        let (height, width) = self.dim();
        if height == 0 || width == 0 {
            return Err(Error::EmptyFrame { height, width });
        }
        match self {
            FrameView::F32(a) => check_finite(a),
            _ => Ok(()),
        }
    }
}

impl<'a> ColorView<'a> {
    /// `(height, width)` of the frame.
    pub fn dim(&self) -> (usize, usize) {
        let (h, w, _) = dispatch!(self, a => a.dim());
        (h, w)
    }

    /// The (R, G, B) pixel at row `y`, column `x` as f32 (panics out of bounds).
    #[inline]
    pub fn value(&self, y: usize, x: usize) -> [f32; 3] {
        dispatch!(self, a => [0, 1, 2].map(|c| a[(y, x, c)].to_f32()))
    }

    /// Checks that the frame is non-empty with 3 channels and, for floats, finite and within
    /// [`FLOAT_INPUT_LIMIT`].
    pub fn validate(&self) -> Result<()> {
        let (height, width, channels) = dispatch!(self, a => a.dim());
        if height == 0 || width == 0 {
            return Err(Error::EmptyFrame { height, width });
        }
        if channels != 3 {
            return Err(Error::Config(format!(
                "a colour frame must have 3 channels (RGB), got {channels}"
            )));
        }
        match self {
            ColorView::F32(a) => check_finite(a),
            _ => Ok(()),
        }
    }
}

impl<'a> VideoView<'a> {
    /// `(frames, height, width)`.
    pub fn dim(&self) -> (usize, usize, usize) {
        dispatch!(self, a => a.dim())
    }

    /// Frame `i` as a [`FrameView`] (panics out of bounds, as indexing does).
    pub fn frame(&self, i: usize) -> FrameView<'a> {
        dispatch!(map *self, a => a.index_axis_move(Axis(0), i))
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
    /// The smallest rectangle holding both `self` and `other`.
    pub fn union(&self, other: &Rect) -> Rect {
        Rect {
            y0: self.y0.min(other.y0),
            x0: self.x0.min(other.x0),
            y1: self.y1.max(other.y1),
            x1: self.x1.max(other.x1),
        }
    }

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

    /// The rectangle moved by `(dy, dx)` and clipped to a `height x width` image; `None`
    /// when nothing of it is left inside.
    pub fn shifted_clipped(
        &self,
        (dy, dx): (i64, i64),
        height: usize,
        width: usize,
    ) -> Option<Self> {
        let clip = |v: usize, d: i64, hi: usize| (v as i64 + d).clamp(0, hi as i64) as usize;
        let r = Rect {
            y0: clip(self.y0, dy, height),
            x0: clip(self.x0, dx, width),
            y1: clip(self.y1, dy, height),
            x1: clip(self.x1, dx, width),
        };
        (r.y1 > r.y0 && r.x1 > r.x0).then_some(r)
    }
}
