//! Binary morphology of motion masks: square dilation, erosion and closing, hole filling,
//! small-region removal, connected-component labelling, and the detector's whole
//! post-processing in one call.
//!
//! The API takes `ndarray` views (`H x W`, any layout; row-major ones are used in place).
//! Underneath, masks are bit-packed 64 pixels to a word and components are found on runs
//! with union-find; scratch space lives in a [`MorphScratch`] reused from frame to frame.
//! The motion detectors work on the packed
//! form directly: [`pack_mask`], [`packed_words`], [`postprocess_packed`],
//! [`remove_small_then_dilate_packed`], [`unpack`].

mod kernels;
mod packed;

use ndarray::{ArrayView2, ArrayViewMut2};

use crate::error::{Error, Result};

pub(crate) use packed::{fill_holes_slice, label_slice};
pub use packed::{
    pack_mask, packed_words, postprocess_packed, remove_small_then_dilate_packed, unpack,
};

/// A maximal horizontal stretch `[start, end)` of equal value on one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Run {
    /// Row index.
    row: u32,
    /// First column.
    start: u32,
    /// One past the last column.
    end: u32,
}

/// Reusable scratch buffers of the morphology operations (no per-frame allocation once warm).
#[derive(Debug, Default, Clone)]
pub struct MorphScratch {
    /// Row-major copy of a view that is not row-major.
    tmp: Vec<bool>,
    /// Row-major labels for an output view that is not row-major.
    labels_tmp: Vec<u32>,
    /// Packed copy of a byte mask.
    packed: Vec<u64>,
    bits_tmp: Vec<u64>,
    runs: Vec<Run>,
    row_first: Vec<u32>,
    parent: Vec<u32>,
    area: Vec<u64>,
    flag: Vec<bool>,
    /// Background runs as the gaps between foreground runs (hole filling fused with the
    /// area filter), their rows' first indices, and the foreground runs left and right of
    /// each (`u32::MAX` at the image edge).
    gaps: Vec<Run>,
    gap_first: Vec<u32>,
    gap_sides: Vec<(u32, u32)>,
    /// Whether each gap belongs to a hole.
    hole: Vec<bool>,
}

/// Runs `op` on the mask as a row-major slice (`op(mask, width, height, scratch)`), through
/// a copy when the view is not row-major.
fn in_place(
    mut mask: ArrayViewMut2<'_, bool>,
    s: &mut MorphScratch,
    op: impl FnOnce(&mut [bool], usize, usize, &mut MorphScratch),
) {
    let (h, w) = mask.dim();
    if let Some(m) = mask.as_slice_mut() {
        op(m, w, h, s);
        return;
    }
    let mut tmp = std::mem::take(&mut s.tmp);
    tmp.clear();
    tmp.extend(mask.iter().copied());
    op(&mut tmp, w, h, s);
    mask.iter_mut().zip(&tmp).for_each(|(d, &v)| *d = v);
    s.tmp = tmp;
}

/// Dilation with a `(2r+1) x (2r+1)` square, in place; pixels outside the image count as
/// background.
pub fn dilate_square(mask: ArrayViewMut2<'_, bool>, r: usize, s: &mut MorphScratch) {
    in_place(mask, s, |m, w, h, s| {
        packed::morph_mask(m, w, h, r, true, false, s)
    });
}

/// Erosion with a `(2r+1) x (2r+1)` square, in place; pixels outside the image count as
/// foreground, so objects touching the border are not eaten from outside.
pub fn erode_square(mask: ArrayViewMut2<'_, bool>, r: usize, s: &mut MorphScratch) {
    in_place(mask, s, |m, w, h, s| {
        packed::morph_mask(m, w, h, r, false, false, s)
    });
}

/// Closing (dilation, then erosion) with a `(2r+1) x (2r+1)` square, in place: joins
/// fragments closer than about `2r` pixels without growing the objects.
pub fn close_square(mask: ArrayViewMut2<'_, bool>, r: usize, s: &mut MorphScratch) {
    in_place(mask, s, |m, w, h, s| {
        packed::morph_mask(m, w, h, r, true, true, s)
    });
}

/// Fills holes in place: background regions not 4-connected to the image border become
/// foreground.
pub fn fill_holes(mask: ArrayViewMut2<'_, bool>, s: &mut MorphScratch) {
    in_place(mask, s, fill_holes_slice);
}

/// Removes, in place, the 8-connected foreground components with fewer than `min_area`
/// pixels.
pub fn remove_small_regions(mask: ArrayViewMut2<'_, bool>, min_area: usize, s: &mut MorphScratch) {
    in_place(mask, s, |m, w, h, s| {
        packed::remove_small_slice(m, w, h, min_area, s)
    });
}

/// The whole post-processing of a motion mask, in place: square closing of radius `r`, hole
/// filling (with `fill`), removal of 8-connected regions under `min_area` pixels. The same
/// as [`close_square`], [`fill_holes`], [`remove_small_regions`] in turn, in one packing.
pub fn postprocess_mask(
    mask: ArrayViewMut2<'_, bool>,
    r: usize,
    fill: bool,
    min_area: usize,
    s: &mut MorphScratch,
) {
    in_place(mask, s, |m, w, h, s| {
        packed::postprocess_slice(m, w, h, r, fill, min_area, s)
    });
}

/// Labels the 8-connected foreground components of `mask` into `labels` (overwritten):
/// 1-based ids in row-major order of first appearance, 0 on the background. Returns the
/// number of components.
///
/// ```rust
/// use fluxcore::morphology::{fill_holes, label_components, MorphScratch};
/// use ndarray::{array, Array2};
///
/// let mut mask = array![
///     [true, true, true, false, false],
///     [true, false, true, false, true],
///     [true, true, true, false, true],
/// ];
/// let mut s = MorphScratch::default();
/// fill_holes(mask.view_mut(), &mut s);
/// assert!(mask[[1, 1]]);
/// let mut labels = Array2::zeros(mask.dim());
/// let n = label_components(mask.view(), labels.view_mut(), &mut s)?;
/// assert_eq!(n, 2);
/// assert_eq!((labels[[1, 1]], labels[[2, 4]]), (1, 2));
/// # Ok::<(), fluxcore::Error>(())
/// ```
///
/// # Errors
/// [`Error::ArrayShape`] when `labels` differs in shape from `mask`.
pub fn label_components(
    mask: ArrayView2<'_, bool>,
    mut labels: ArrayViewMut2<'_, u32>,
    s: &mut MorphScratch,
) -> Result<u32> {
    check_shape("the label image", mask.dim(), labels.dim())?;
    let (h, w) = mask.dim();
    let mut tmp = std::mem::take(&mut s.tmp);
    let m = match mask.as_slice() {
        Some(m) => m,
        None => {
            tmp.clear();
            tmp.extend(mask.iter().copied());
            &tmp[..]
        }
    };
    let n = match labels.as_slice_mut() {
        Some(l) => label_slice(m, w, h, l, s),
        None => {
            let mut lt = std::mem::take(&mut s.labels_tmp);
            lt.clear();
            lt.resize(w * h, 0);
            let n = label_slice(m, w, h, &mut lt, s);
            labels.iter_mut().zip(&lt).for_each(|(d, &v)| *d = v);
            s.labels_tmp = lt;
            n
        }
    };
    s.tmp = tmp;
    Ok(n)
}

/// [`Error::ArrayShape`] unless `got == expected` (both `(height, width)`).
pub(crate) fn check_shape(
    what: &'static str,
    expected: (usize, usize),
    got: (usize, usize),
) -> Result<()> {
    if got == expected {
        return Ok(());
    }
    Err(Error::ArrayShape {
        what,
        expected_height: expected.0,
        expected_width: expected.1,
        got_height: got.0,
        got_width: got.1,
    })
}

#[cfg(test)]
mod tests;
