//! The implementation behind the morphology API: masks bit-packed 64 pixels to a word
//! (square dilation and erosion as word shifts, see `kernels`), and connected components as
//! runs (maximal horizontal stretches of equal value) linked by union-find, so that the cost
//! follows the number of runs, not the number of pixels.

use rayon::prelude::*;

use super::kernels::{morph_bits, pack_row, unpack_row};
use super::{MorphScratch, Run};

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[parent[i as usize] as usize];
        parent[i as usize] = p;
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// Links the runs in `s.runs` (rows delimited by `s.row_first`) of adjacent rows that touch
/// (8-connectivity with `diagonal`, 4-connectivity otherwise) in the union-find `s.parent`.
fn link_runs(height: usize, diagonal: bool, s: &mut MorphScratch) {
    s.parent.clear();
    s.parent.extend(0..s.runs.len() as u32);
    link_run_list(&s.runs, &s.row_first, height, diagonal, 0, &mut s.parent);
}

/// Links `runs` (rows delimited by `row_first`, `height + 1` entries) of adjacent rows that
/// touch, as union-find nodes `base + index` of `parent`.
fn link_run_list(
    runs: &[Run],
    row_first: &[u32],
    height: usize,
    diagonal: bool,
    base: u32,
    parent: &mut [u32],
) {
    let reach = u32::from(diagonal);
    for y in 1..height {
        let (a0, a1) = (row_first[y - 1] as usize, row_first[y] as usize);
        let b1 = row_first[y + 1] as usize;
        let (mut i, mut j) = (a0, a1);
        while i < a1 && j < b1 {
            let (a, b) = (runs[i], runs[j]);
            if a.start < b.end + reach && b.start < a.end + reach {
                union(parent, base + i as u32, base + j as u32);
            }
            if a.end < b.end {
                i += 1;
            } else {
                j += 1;
            }
        }
    }
}

/// Sums the pixels of each linked component into `s.area[root]`; returns the number of runs.
fn component_areas(s: &mut MorphScratch) -> usize {
    let n = s.runs.len();
    s.area.clear();
    s.area.resize(n, 0);
    for i in 0..n {
        let root = find(&mut s.parent, i as u32) as usize;
        s.area[root] += u64::from(s.runs[i].end - s.runs[i].start);
    }
    n
}

/// Sets `s.flag[root]` for the linked runs' components that touch the image border; returns
/// the number of runs. The unflagged background components are the holes.
fn flag_border_components(width: usize, height: usize, s: &mut MorphScratch) -> usize {
    let n = s.runs.len();
    s.flag.clear();
    s.flag.resize(n, false);
    flag_border_runs(&s.runs, 0, width, height, &mut s.parent, &mut s.flag);
    n
}

/// Sets `flag[root]` for the components (union-find nodes `base + index` of `parent`) of
/// the `runs` that touch the image border.
fn flag_border_runs(
    runs: &[Run],
    base: usize,
    width: usize,
    height: usize,
    parent: &mut [u32],
    flag: &mut [bool],
) {
    for (i, run) in runs.iter().enumerate() {
        let at_border = run.row == 0
            || run.row as usize == height - 1
            || run.start == 0
            || run.end as usize == width;
        if at_border {
            let root = find(parent, (base + i) as u32);
            flag[root as usize] = true;
        }
    }
}

/// A bit-packed copy of a mask: row `y` is `words` u64 words, pixel `x` is bit `x % 64` of
/// word `x / 64`; bits past the width are kept clear.
pub(super) struct Bits<'a> {
    pub(super) words: usize,
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) data: &'a mut Vec<u64>,
}

impl Bits<'_> {
    fn row(&self, y: usize) -> &[u64] {
        &self.data[y * self.words..(y + 1) * self.words]
    }

    /// Mask of the valid bits of the last word of a row.
    pub(super) fn tail_mask(&self) -> u64 {
        match self.width % 64 {
            0 => u64::MAX,
            n => (1u64 << n) - 1,
        }
    }
}

/// Packs a row-major `width x height` mask into the form of [`postprocess_packed`] (`out`
/// resized to fit); returns the words per row.
pub fn pack_mask(mask: &[bool], width: usize, height: usize, out: &mut Vec<u64>) -> usize {
    let words = width.div_ceil(64);
    out.clear();
    out.resize(words * height, 0);
    for (row, dst) in mask.chunks_exact(width).zip(out.chunks_exact_mut(words)) {
        pack_row(row, dst);
    }
    words
}

/// Collects the runs of `value` of the packed mask into `s.runs` / `s.row_first`.
fn collect_runs_bits(b: &Bits<'_>, value: bool, s: &mut MorphScratch) {
    s.runs.clear();
    s.row_first.clear();
    let tail = b.tail_mask();
    let last = b.words - 1;
    for y in 0..b.height {
        s.row_first.push(s.runs.len() as u32);
        let row = b.row(y);
        // Rows without a run of `value` are common (sparse motion masks): one vectorised test.
        let empty = if value {
            row.iter().fold(0, |a, &w| a | w) == 0
        } else {
            row[..last].iter().fold(u64::MAX, |a, &w| a & w) & (row[last] | !tail) == u64::MAX
        };
        if empty {
            continue;
        }
        // Each set bit of `edges` is a transition, a run's start or its end (the bit after
        // its last); words without one cost a few instructions.
        let (mut in_run, mut start, mut carry) = (false, 0u32, 0u64);
        for (i, &raw) in row.iter().enumerate() {
            let mut w = if value { raw } else { !raw };
            if i == last {
                w &= tail;
            }
            let mut edges = w ^ ((w << 1) | carry);
            carry = w >> 63;
            while edges != 0 {
                let pos = (i * 64) as u32 + edges.trailing_zeros();
                if in_run {
                    s.runs.push(Run {
                        row: y as u32,
                        start,
                        end: pos,
                    });
                } else {
                    start = pos;
                }
                in_run = !in_run;
                edges &= edges - 1;
            }
        }
        if in_run {
            s.runs.push(Run {
                row: y as u32,
                start,
                end: b.width as u32,
            });
        }
    }
    s.row_first.push(s.runs.len() as u32);
}

/// Words per row of a bit-packed mask of `width` pixels (see [`postprocess_packed`]).
pub fn packed_words(width: usize) -> usize {
    width.div_ceil(64)
}

/// [`postprocess_mask`](super::postprocess_mask) on a bit-packed mask: row `y` is the [`packed_words`] u64 words
/// `data[y * words..(y + 1) * words]`, pixel `x` is bit `x % 64` of word `x / 64`, and the
/// bits past the width are clear (they stay clear). The motion detector thresholds straight
/// into this form, so the mask is packed once, in parallel, and never copied as bytes.
pub fn postprocess_packed(
    data: &mut Vec<u64>,
    width: usize,
    height: usize,
    r: usize,
    fill: bool,
    min_area: usize,
    s: &mut MorphScratch,
) {
    if width == 0 || height == 0 {
        return;
    }
    let words = packed_words(width);
    let mut tmp = std::mem::take(&mut s.bits_tmp);
    let mut b = Bits {
        words,
        width,
        height,
        data,
    };
    morph_square(&mut b, r, true, &mut tmp);
    morph_square(&mut b, r, false, &mut tmp);
    if fill && min_area > 1 {
        fill_and_filter_bits(&mut b, min_area, s);
        s.bits_tmp = tmp;
        return;
    }
    if fill {
        collect_runs_bits(&b, false, s);
        link_runs(height, false, s);
        let n = flag_border_components(width, height, s);
        for i in 0..n {
            let root = find(&mut s.parent, i as u32);
            if !s.flag[root as usize] {
                let run = s.runs[i];
                let row = &mut b.data[run.row as usize * words..(run.row as usize + 1) * words];
                set_bits(row, run.start as usize, run.end as usize, true);
            }
        }
    }
    remove_small_bits(&mut b, min_area, s);
    s.bits_tmp = tmp;
}

/// Clears the 8-connected regions of the packed mask under `min_area` pixels.
fn remove_small_bits(b: &mut Bits<'_>, min_area: usize, s: &mut MorphScratch) {
    if min_area <= 1 {
        return;
    }
    let words = b.words;
    collect_runs_bits(b, true, s);
    link_runs(b.height, true, s);
    let n = component_areas(s);
    for i in 0..n {
        let root = find(&mut s.parent, i as u32) as usize;
        if s.area[root] < min_area as u64 {
            let run = s.runs[i];
            let row = &mut b.data[run.row as usize * words..(run.row as usize + 1) * words];
            set_bits(row, run.start as usize, run.end as usize, false);
        }
    }
}

/// On a bit-packed mask (as [`postprocess_packed`]): removes the 8-connected regions under
/// `min_area` pixels, then dilates with a `(2r+1) x (2r+1)` square (pixels outside the
/// image count as background). The same as
/// [`remove_small_regions`](super::remove_small_regions) and then
/// [`dilate_square`](super::dilate_square), without unpacking between them.
pub fn remove_small_then_dilate_packed(
    data: &mut Vec<u64>,
    width: usize,
    height: usize,
    min_area: usize,
    r: usize,
    s: &mut MorphScratch,
) {
    if width == 0 || height == 0 {
        return;
    }
    let words = packed_words(width);
    let mut tmp = std::mem::take(&mut s.bits_tmp);
    let mut b = Bits {
        words,
        width,
        height,
        data,
    };
    remove_small_bits(&mut b, min_area, s);
    morph_square(&mut b, r, true, &mut tmp);
    s.bits_tmp = tmp;
}

/// Hole filling followed by the removal of 8-connected regions under `min_area` pixels, in
/// one labelling: the foreground runs are collected once and the background runs are the
/// gaps between them. A hole (a 4-connected background component off the border) joins the
/// foreground runs left and right of each of its runs, which are the regions around and
/// inside it, so that the union-find then holds the regions of the filled mask and their
/// areas without a second collection and linking.
fn fill_and_filter_bits(b: &mut Bits<'_>, min_area: usize, s: &mut MorphScratch) {
    let (width, height, words) = (b.width, b.height, b.words);
    collect_runs_bits(b, true, s);
    s.gaps.clear();
    s.gap_first.clear();
    s.gap_sides.clear();
    for y in 0..height {
        s.gap_first.push(s.gaps.len() as u32);
        let (f0, f1) = (s.row_first[y], s.row_first[y + 1]);
        let mut prev = (0u32, u32::MAX);
        for k in f0..f1 {
            let run = s.runs[k as usize];
            if run.start > prev.0 {
                s.gaps.push(Run {
                    row: y as u32,
                    start: prev.0,
                    end: run.start,
                });
                s.gap_sides.push((prev.1, k));
            }
            prev = (run.end, k);
        }
        if (prev.0 as usize) < width {
            s.gaps.push(Run {
                row: y as u32,
                start: prev.0,
                end: width as u32,
            });
            s.gap_sides.push((prev.1, u32::MAX));
        }
    }
    s.gap_first.push(s.gaps.len() as u32);
    let (nf, ng) = (s.runs.len(), s.gaps.len());
    s.parent.clear();
    s.parent.extend(0..(nf + ng) as u32);
    link_run_list(&s.runs, &s.row_first, height, true, 0, &mut s.parent);
    link_run_list(
        &s.gaps,
        &s.gap_first,
        height,
        false,
        nf as u32,
        &mut s.parent,
    );
    // Background components touching the border are not holes.
    s.flag.clear();
    s.flag.resize(nf + ng, false);
    flag_border_runs(&s.gaps, nf, width, height, &mut s.parent, &mut s.flag);
    // Marks the holes' runs before their components change.
    s.hole.clear();
    for i in 0..ng {
        let root = find(&mut s.parent, (nf + i) as u32) as usize;
        s.hole.push(!s.flag[root]);
    }
    for i in 0..ng {
        if s.hole[i] {
            let (left, right) = s.gap_sides[i];
            for side in [left, right] {
                if side != u32::MAX {
                    union(&mut s.parent, (nf + i) as u32, side);
                }
            }
        }
    }
    // The filled mask's runs: node i < nf is foreground run i, node nf + j hole gap j.
    let filled = |i: usize, s: &MorphScratch| match i.checked_sub(nf) {
        None => Some(s.runs[i]),
        Some(j) => s.hole[j].then_some(s.gaps[j]),
    };
    s.area.clear();
    s.area.resize(nf + ng, 0);
    for i in 0..nf + ng {
        if let Some(run) = filled(i, s) {
            let root = find(&mut s.parent, i as u32) as usize;
            s.area[root] += u64::from(run.end - run.start);
        }
    }
    for i in 0..nf + ng {
        let Some(run) = filled(i, s) else {
            continue;
        };
        let root = find(&mut s.parent, i as u32) as usize;
        let value = s.area[root] >= min_area as u64;
        // Foreground runs that stay need no change.
        if i >= nf || !value {
            let row = &mut b.data[run.row as usize * words..(run.row as usize + 1) * words];
            set_bits(row, run.start as usize, run.end as usize, value);
        }
    }
}

/// Sets (`value`) or clears bits `start..end` of one packed row.
fn set_bits(row: &mut [u64], start: usize, end: usize, value: bool) {
    let mut x = start;
    while x < end {
        let (word, bit) = (x / 64, x % 64);
        let n = (64 - bit).min(end - x);
        let m = if n == 64 {
            u64::MAX
        } else {
            ((1u64 << n) - 1) << bit
        };
        if value {
            row[word] |= m;
        } else {
            row[word] &= !m;
        }
        x += n;
    }
}

/// Unpacks a bit-packed mask (see [`postprocess_packed`]) into `mask`, rows in parallel.
pub fn unpack(data: &[u64], width: usize, height: usize, mask: &mut [bool]) {
    let words = packed_words(width);
    if width == 0 || height == 0 {
        return;
    }
    // Row blocks of about 64k pixels: big enough to amortise a task.
    let rows = (65536 / width).clamp(1, height);
    mask[..width * height]
        .par_chunks_mut(rows * width)
        .zip(data[..words * height].par_chunks(rows * words))
        .for_each(|(m, d)| {
            for (row, src) in m.chunks_exact_mut(width).zip(d.chunks_exact(words)) {
                unpack_row(src, row);
            }
        });
}

/// Square dilation (`dilate`) or erosion of radius `r` of the packed mask. One word's shifts
/// reach 63 pixels; a wider square is the Minkowski sum of narrower ones, and with the
/// windows clipped to the image the composition stays exact (the intermediate pixel of any
/// pair lies between them, so inside the image).
fn morph_square(b: &mut Bits<'_>, r: usize, dilate: bool, tmp: &mut Vec<u64>) {
    let mut left = r;
    while left > 0 {
        let k = left.min(63);
        morph_bits(b, k, dilate, tmp);
        left -= k;
    }
}

/// Unpacks sequentially when the mask is one parallel block anyway (the per-blob masks of
/// the segmenter, which already runs blobs in parallel).
fn unpack_small(data: &[u64], width: usize, height: usize, mask: &mut [bool]) {
    let words = packed_words(width);
    if width == 0 || height == 0 {
        return;
    }
    if width * height > 65536 {
        unpack(data, width, height, mask);
        return;
    }
    for (row, src) in mask.chunks_exact_mut(width).zip(data.chunks_exact(words)) {
        unpack_row(src, row);
    }
}

/// Square dilation (`dilate`) or erosion of a row-major `width x height` mask, in place.
pub(super) fn morph_mask(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    dilate: bool,
    close: bool,
    s: &mut MorphScratch,
) {
    if r == 0 || width == 0 || height == 0 {
        return;
    }
    let mut data = std::mem::take(&mut s.packed);
    let mut tmp = std::mem::take(&mut s.bits_tmp);
    let words = pack_mask(mask, width, height, &mut data);
    let mut b = Bits {
        words,
        width,
        height,
        data: &mut data,
    };
    morph_square(&mut b, r, dilate, &mut tmp);
    if close {
        morph_square(&mut b, r, !dilate, &mut tmp);
    }
    unpack_small(&data, width, height, mask);
    s.packed = data;
    s.bits_tmp = tmp;
}

/// Packs `mask` into `s.packed` and collects the runs of `value` with their links
/// (8-connectivity with `diagonal`, otherwise 4-connectivity).
fn label_runs(
    mask: &[bool],
    width: usize,
    height: usize,
    value: bool,
    diagonal: bool,
    s: &mut MorphScratch,
) {
    let mut data = std::mem::take(&mut s.packed);
    let words = pack_mask(mask, width, height, &mut data);
    let b = Bits {
        words,
        width,
        height,
        data: &mut data,
    };
    collect_runs_bits(&b, value, s);
    s.packed = data;
    link_runs(height, diagonal, s);
}

/// Hole filling of a row-major `width x height` mask, in place: background regions not
/// 4-connected to the image border become foreground.
pub(crate) fn fill_holes_slice(
    mask: &mut [bool],
    width: usize,
    height: usize,
    s: &mut MorphScratch,
) {
    if width == 0 || height == 0 {
        return;
    }
    label_runs(mask, width, height, false, false, s);
    let n = flag_border_components(width, height, s);
    for i in 0..n {
        let root = find(&mut s.parent, i as u32);
        if !s.flag[root as usize] {
            let run = s.runs[i];
            let base = run.row as usize * width;
            mask[base + run.start as usize..base + run.end as usize].fill(true);
        }
    }
}

/// Removes the 8-connected foreground components under `min_area` pixels of a row-major
/// `width x height` mask, in place.
pub(super) fn remove_small_slice(
    mask: &mut [bool],
    width: usize,
    height: usize,
    min_area: usize,
    s: &mut MorphScratch,
) {
    if min_area <= 1 || width == 0 || height == 0 {
        return;
    }
    label_runs(mask, width, height, true, true, s);
    let n = component_areas(s);
    for i in 0..n {
        let root = find(&mut s.parent, i as u32) as usize;
        if s.area[root] < min_area as u64 {
            let run = s.runs[i];
            let base = run.row as usize * width;
            mask[base + run.start as usize..base + run.end as usize].fill(false);
        }
    }
}

/// 8-connected components of a row-major `width x height` mask: `labels` (as many values)
/// gets the 1-based ids in row-major order of first appearance, 0 on the background.
/// Returns the number of components.
pub(crate) fn label_slice(
    mask: &[bool],
    width: usize,
    height: usize,
    labels: &mut [u32],
    s: &mut MorphScratch,
) -> u32 {
    labels.fill(0);
    if width == 0 || height == 0 {
        return 0;
    }
    label_runs(mask, width, height, true, true, s);
    let n = s.runs.len();
    // `area` doubles as the root -> label map.
    s.area.clear();
    s.area.resize(n, 0);
    let mut next = 0u32;
    for i in 0..n {
        let root = find(&mut s.parent, i as u32) as usize;
        if s.area[root] == 0 {
            next += 1;
            s.area[root] = u64::from(next);
        }
        let run = s.runs[i];
        let base = run.row as usize * width;
        labels[base + run.start as usize..base + run.end as usize].fill(s.area[root] as u32);
    }
    next
}

/// The whole post-processing of a row-major `width x height` mask, in place (see
/// [`postprocess_packed`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn postprocess_slice(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    fill: bool,
    min_area: usize,
    s: &mut MorphScratch,
) {
    if width == 0 || height == 0 {
        return;
    }
    let mut data = std::mem::take(&mut s.packed);
    pack_mask(mask, width, height, &mut data);
    postprocess_packed(&mut data, width, height, r, fill, min_area, s);
    unpack(&data, width, height, mask);
    s.packed = data;
}
