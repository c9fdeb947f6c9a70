//! Binary morphology on row-major `bool` masks: square closing, hole filling, connected
//! components by runs, and small-region removal.
//!
//! Masks are `&[bool]` of `height * width` values. Work is done on runs (maximal horizontal
//! stretches of equal value) with union-find, so the cost follows the number of runs, not the
//! number of pixels, and scratch space is kept in [`MorphScratch`] for reuse from frame to frame.

use rayon::prelude::*;

/// A maximal horizontal stretch `[start, end)` of equal value on one row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Run {
    /// Row index.
    pub row: u32,
    /// First column.
    pub start: u32,
    /// One past the last column.
    pub end: u32,
}

/// Reusable scratch buffers of the morphology operations (no per-frame allocation once warm).
#[derive(Debug, Default, Clone)]
pub struct MorphScratch {
    tmp: Vec<bool>,
    runs: Vec<Run>,
    row_first: Vec<u32>,
    parent: Vec<u32>,
    area: Vec<u64>,
    flag: Vec<bool>,
}

/// Dilation with a `(2r+1) x (2r+1)` square; pixels outside the image count as background.
pub fn dilate_square(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    s: &mut MorphScratch,
) {
    morph_square(mask, width, height, r, s, true);
}

/// Erosion with a `(2r+1) x (2r+1)` square; pixels outside the image count as foreground, so
/// objects touching the border are not eaten from outside.
pub fn erode_square(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    s: &mut MorphScratch,
) {
    morph_square(mask, width, height, r, s, false);
}

/// Closing (dilation, then erosion) with a `(2r+1) x (2r+1)` square: joins fragments closer
/// than about `2r` pixels without growing the objects.
pub fn close_square(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    s: &mut MorphScratch,
) {
    if r == 0 {
        return;
    }
    dilate_square(mask, width, height, r, s);
    erode_square(mask, width, height, r, s);
}

fn morph_square(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    s: &mut MorphScratch,
    dilate: bool,
) {
    if r == 0 || width == 0 || height == 0 {
        return;
    }
    morph_square_impl(mask, width, height, r, &mut s.tmp, dilate);
}

/// `dst |= src` (dilation) or `dst &= src` (erosion), byte-wise.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn combine_rows(dst: &mut [bool], src: &[bool], dilate: bool) {
    if dilate {
        dst.iter_mut().zip(src).for_each(|(o, &v)| *o |= v);
    } else {
        dst.iter_mut().zip(src).for_each(|(o, &v)| *o &= v);
    }
}

/// Separable square max (dilation) or min (erosion), rows in parallel.
fn morph_square_impl(
    mask: &mut [bool],
    width: usize,
    height: usize,
    r: usize,
    tmp: &mut Vec<bool>,
    dilate: bool,
) {
    // Horizontal pass into tmp: window clipped to the row.
    if tmp.len() != mask.len() {
        tmp.clear();
        tmp.resize(mask.len(), false);
    }
    tmp.par_chunks_mut(width)
        .zip(mask.par_chunks(width))
        .with_min_len(16)
        .for_each(|(dst, src)| {
            dst.copy_from_slice(src);
            for k in 1..=r.min(width - 1) {
                combine_rows(&mut dst[..width - k], &src[k..], dilate);
                combine_rows(&mut dst[k..], &src[..width - k], dilate);
            }
        });
    // Vertical pass back into mask: window clipped to the image.
    let tmp = &tmp[..];
    mask.par_chunks_mut(width)
        .enumerate()
        .with_min_len(16)
        .for_each(|(y, dst)| {
            let lo = y.saturating_sub(r);
            let hi = (y + r).min(height - 1);
            dst.copy_from_slice(&tmp[lo * width..(lo + 1) * width]);
            for yy in lo + 1..=hi {
                combine_rows(dst, &tmp[yy * width..(yy + 1) * width], dilate);
            }
        });
}

/// First index `>= from` where `row` equals `value`, or `row.len()`. Scans 32 pixels per step
/// (an unrolled compare-and-or the compiler vectorises), then pins the position down.
#[inline]
fn find_from(row: &[bool], from: usize, value: bool) -> usize {
    const CHUNK: usize = 32;
    let mut x = from;
    while x + CHUNK <= row.len() {
        let hit = match <&[bool; CHUNK]>::try_from(&row[x..x + CHUNK]) {
            Ok(c) => c.iter().fold(false, |acc, &b| acc | (b == value)),
            Err(_) => true,
        };
        if hit {
            break;
        }
        x += CHUNK;
    }
    while x < row.len() && row[x] != value {
        x += 1;
    }
    x
}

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

/// Collects the runs of pixels equal to `value` into `s.runs` (row-major order) with
/// `s.row_first[y]` = index of row `y`'s first run, then links runs of adjacent rows in
/// `s.parent`. `diagonal` selects 8-connectivity, otherwise 4-connectivity.
fn label_runs(
    mask: &[bool],
    width: usize,
    height: usize,
    value: bool,
    diagonal: bool,
    s: &mut MorphScratch,
) {
    s.runs.clear();
    s.row_first.clear();
    for (y, row) in mask.chunks_exact(width).enumerate() {
        s.row_first.push(s.runs.len() as u32);
        let mut x = find_from(row, 0, value);
        while x < width {
            let end = find_from(row, x, !value);
            s.runs.push(Run {
                row: y as u32,
                start: x as u32,
                end: end as u32,
            });
            x = find_from(row, end, value);
        }
    }
    s.row_first.push(s.runs.len() as u32);
    s.parent.clear();
    s.parent.extend(0..s.runs.len() as u32);
    let reach = u32::from(diagonal);
    for y in 1..height {
        let (a0, a1) = (s.row_first[y - 1] as usize, s.row_first[y] as usize);
        let b1 = s.row_first[y + 1] as usize;
        let (mut i, mut j) = (a0, a1);
        while i < a1 && j < b1 {
            let (a, b) = (s.runs[i], s.runs[j]);
            if a.start < b.end + reach && b.start < a.end + reach {
                union(&mut s.parent, i as u32, j as u32);
            }
            if a.end < b.end {
                i += 1;
            } else {
                j += 1;
            }
        }
    }
}

/// Fills holes: background regions not 4-connected to the image border become foreground.
pub fn fill_holes(mask: &mut [bool], width: usize, height: usize, s: &mut MorphScratch) {
    if width == 0 || height == 0 {
        return;
    }
    label_runs(mask, width, height, false, false, s);
    let n = s.runs.len();
    s.flag.clear();
    s.flag.resize(n, false);
    for i in 0..n {
        let run = s.runs[i];
        if run.row == 0
            || run.row as usize == height - 1
            || run.start == 0
            || run.end as usize == width
        {
            let root = find(&mut s.parent, i as u32);
            s.flag[root as usize] = true;
        }
    }
    for i in 0..n {
        let root = find(&mut s.parent, i as u32);
        if !s.flag[root as usize] {
            let run = s.runs[i];
            let base = run.row as usize * width;
            mask[base + run.start as usize..base + run.end as usize].fill(true);
        }
    }
}

/// Removes 8-connected foreground components with fewer than `min_area` pixels.
pub fn remove_small_regions(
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
    let n = s.runs.len();
    s.area.clear();
    s.area.resize(n, 0);
    for i in 0..n {
        let root = find(&mut s.parent, i as u32) as usize;
        s.area[root] += u64::from(s.runs[i].end - s.runs[i].start);
    }
    for i in 0..n {
        let root = find(&mut s.parent, i as u32) as usize;
        if s.area[root] < min_area as u64 {
            let run = s.runs[i];
            let base = run.row as usize * width;
            mask[base + run.start as usize..base + run.end as usize].fill(false);
        }
    }
}

/// Labels 8-connected foreground components: `labels[i]` = 1-based component id (row-major
/// order of first appearance), 0 on background. Returns the number of components.
pub fn label_components(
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
    s.area.clear();
    s.area.resize(n, 0); // reused as root -> label map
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn from_str(rows: &[&str]) -> (Vec<bool>, usize, usize) {
        let w = rows[0].len();
        let m = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c == '#'))
            .collect();
        (m, w, rows.len())
    }

    #[test]
    fn ring_hole_is_filled_but_border_notch_is_not() {
        let (mut m, w, h) = from_str(&[
            ".......", //
            ".###...", //
            ".#.#...", //
            ".###.#.", //
            ".....#.", //
            "....#.#", //
        ]);
        let mut s = MorphScratch::default();
        fill_holes(&mut m, w, h, &mut s);
        assert!(m[2 * w + 2]);
        assert!(!m[5 * w + 5]); // touches the bottom border
        assert!(!m[0]);
    }

    #[test]
    fn small_regions_go_diagonal_counts() {
        let (mut m, w, h) = from_str(&[
            "#.....", //
            ".#..##", //
            "......", //
        ]);
        let mut s = MorphScratch::default();
        remove_small_regions(&mut m, w, h, 2, &mut s);
        assert!(m[0] && m[w + 1]); // diagonal pair = one region of 2
        assert!(m[w + 4] && m[w + 5]);
        remove_small_regions(&mut m, w, h, 3, &mut s);
        assert!(m.iter().all(|&v| !v));
    }

    #[test]
    fn closing_joins_a_gap_and_keeps_border_objects() {
        let (mut m, w, h) = from_str(&[
            "##.##...", //
            "##.##...", //
            "........", //
        ]);
        let mut s = MorphScratch::default();
        close_square(&mut m, w, h, 1, &mut s);
        assert!(m[2] && m[w + 2]);
        assert!(m[0]); // not eroded from outside
        assert!(!m[2 * w + 7]);
    }

    fn naive_dilate(m: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
        let mut out = vec![false; m.len()];
        for y in 0..h {
            for x in 0..w {
                let mut v = false;
                for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                        v |= m[yy * w + xx];
                    }
                }
                out[y * w + x] = v;
            }
        }
        out
    }

    proptest! {
        #[test]
        fn dilation_matches_naive(bits in proptest::collection::vec(any::<bool>(), 60), r in 0usize..4) {
            let (w, h) = (10, 6);
            let mut m = bits.clone();
            let mut s = MorphScratch::default();
            dilate_square(&mut m, w, h, r, &mut s);
            prop_assert_eq!(m, naive_dilate(&bits, w, h, r));
        }

        #[test]
        fn labels_partition_foreground(bits in proptest::collection::vec(any::<bool>(), 80)) {
            let (w, h) = (10, 8);
            let mut labels = vec![0u32; 80];
            let mut s = MorphScratch::default();
            let n = label_components(&bits, w, h, &mut labels, &mut s);
            for i in 0..80 {
                prop_assert_eq!(bits[i], labels[i] != 0);
                prop_assert!(labels[i] <= n);
                // 8-neighbours on the foreground share the label
                let (x, y) = (i % w, i / w);
                if bits[i] && x + 1 < w && y + 1 < h && bits[i + w + 1] {
                    prop_assert_eq!(labels[i], labels[i + w + 1]);
                }
            }
        }
    }
}
