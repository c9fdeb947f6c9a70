//! The tuned word loops of the bit-packed morphology: packing and unpacking rows, and the
//! horizontal and vertical passes of the square dilation / erosion. Why they are shaped as
//! they are: docs/segment-kernels.md.

use super::packed::Bits;

/// Packs one row of bools into bits; whole 64-pixel words as fixed-size arrays, which the
/// compiler turns into byte compares and a movemask.
#[multiversion::multiversion(targets("x86_64+avx2"))]
pub(super) fn pack_row(row: &[bool], dst: &mut [u64]) {
    let mut chunks = row.chunks_exact(64);
    for (chunk, word) in (&mut chunks).zip(dst.iter_mut()) {
        if let Ok(c) = <&[bool; 64]>::try_from(chunk) {
            let mut w = 0u64;
            for (j, &b) in c.iter().enumerate() {
                w |= u64::from(b) << j;
            }
            *word = w;
        }
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        if let Some(word) = dst.last_mut() {
            *word = rest
                .iter()
                .enumerate()
                .fold(0u64, |w, (j, &b)| w | (u64::from(b) << j));
        }
    }
}

/// Square dilation (`dilate`) or erosion of the packed mask, windows clipped to the image
/// (outside pixels never count), using `tmp` for the horizontal pass.
///
/// Both passes run over the whole word array at once rather than row by row: rows are only
/// a few words long, and per-row loops cost more than the work. The
/// horizontal pass treats the array as one long row and then redoes the two end words of
/// every row, whose neighbours across the row ends were wrong; the vertical pass ORs (ANDs)
/// the `2r + 1` rows of the window in one sweep, over a copy padded with neutral rows, so
/// that the window is clipped to the image without edge cases.
pub(super) fn morph_bits(b: &mut Bits<'_>, r: usize, dilate: bool, tmp: &mut Vec<u64>) {
    let (words, height) = (b.words, b.height);
    let len = b.data.len();
    if len == 0 {
        return;
    }
    let tail = b.tail_mask();
    let fill = if dilate { 0 } else { u64::MAX };
    // A window wider than the row covers it whole: clip the horizontal radius to the row.
    let rh = r.min(63).min(b.width.saturating_sub(1)) as u32;
    let data = &mut b.data[..];
    if !dilate {
        // Bits past the width are clear; for erosion they must be neutral (set).
        data.chunks_exact_mut(words)
            .for_each(|row| row[words - 1] |= !tail);
    }
    // tmp holds the horizontal pass between rv neutral rows above and below, so that the
    // vertical window never needs clipping.
    let rv = r.min(height - 1);
    let pad = rv * words;
    // Only the padding needs the neutral value: the horizontal pass writes the rest.
    tmp.resize(len + 2 * pad, fill);
    tmp[..pad].fill(fill);
    tmp[pad + len..].fill(fill);
    let horiz = &mut tmp[pad..pad + len];
    let one = |prev: u64, cur: u64, next: u64| morph_word(prev, cur, next, rh, dilate);
    if len > 2 {
        let inner = &mut horiz[1..len - 1];
        match (rh, dilate) {
            (1, true) => morph_words::<1, true>(data, inner),
            (2, true) => morph_words::<2, true>(data, inner),
            (3, true) => morph_words::<3, true>(data, inner),
            (1, false) => morph_words::<1, false>(data, inner),
            (2, false) => morph_words::<2, false>(data, inner),
            (3, false) => morph_words::<3, false>(data, inner),
            _ => {
                for (i, d) in inner.iter_mut().enumerate() {
                    *d = one(data[i], data[i + 1], data[i + 2]);
                }
            }
        }
    }
    match (rh, dilate) {
        (1, true) => fix_row_ends::<1, true>(data, horiz, words, tail),
        (2, true) => fix_row_ends::<2, true>(data, horiz, words, tail),
        (3, true) => fix_row_ends::<3, true>(data, horiz, words, tail),
        (1, false) => fix_row_ends::<1, false>(data, horiz, words, tail),
        (2, false) => fix_row_ends::<2, false>(data, horiz, words, tail),
        (3, false) => fix_row_ends::<3, false>(data, horiz, words, tail),
        _ => {
            for (row, out) in data.chunks_exact(words).zip(horiz.chunks_exact_mut(words)) {
                let last = words - 1;
                let next = if last > 0 { row[1] } else { fill };
                out[0] = one(fill, row[0], next);
                if last > 0 {
                    out[last] = one(row[last - 1], row[last], fill);
                }
                out[last] &= tail;
            }
        }
    }
    // The horizontal rows' tails are clear, so the output's are too.
    match (rv, dilate) {
        (1, true) => morph_rows::<3, true>(tmp, words, data),
        (2, true) => morph_rows::<5, true>(tmp, words, data),
        (3, true) => morph_rows::<7, true>(tmp, words, data),
        (1, false) => morph_rows::<3, false>(tmp, words, data),
        (2, false) => morph_rows::<5, false>(tmp, words, data),
        (3, false) => morph_rows::<7, false>(tmp, words, data),
        _ => {
            data.copy_from_slice(&tmp[..len]);
            for k in 1..=2 * rv {
                let src = &tmp[k * words..k * words + len];
                if dilate {
                    data.iter_mut().zip(src).for_each(|(d, &v)| *d |= v);
                } else {
                    data.iter_mut().zip(src).for_each(|(d, &v)| *d &= v);
                }
            }
        }
    }
}

/// `out[i] = OR (AND) of padded[i + k * words]` for `k < K`: the vertical pass of
/// [`morph_bits`] in one sweep over the padded array, the window's rows as fixed slices.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn morph_rows<const K: usize, const DILATE: bool>(padded: &[u64], words: usize, out: &mut [u64]) {
    let n = out.len();
    let rows: [&[u64]; K] = std::array::from_fn(|k| &padded[k * words..k * words + n]);
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = rows[0][i];
        for row in &rows[1..] {
            acc = if DILATE { acc | row[i] } else { acc & row[i] };
        }
        *o = acc;
    }
}

/// One word of the horizontal dilation / erosion of radius `rh` (< 64) given its neighbours.
#[inline(always)]
fn morph_word(prev: u64, cur: u64, next: u64, rh: u32, dilate: bool) -> u64 {
    let mut acc = cur;
    for k in 1..rh + 1 {
        let from_left = (cur << k) | (prev >> (64 - k));
        let from_right = (cur >> k) | (next << (64 - k));
        acc = if dilate {
            acc | from_left | from_right
        } else {
            acc & from_left & from_right
        };
    }
    acc
}

/// Redoes the first and last word of every row after the whole-array horizontal pass, with
/// neutral words beyond the row's ends, and clears the bits past the width.
#[inline(always)]
fn fix_row_ends<const R: u32, const DILATE: bool>(
    data: &[u64],
    horiz: &mut [u64],
    words: usize,
    tail: u64,
) {
    let fill = if DILATE { 0 } else { u64::MAX };
    let last = words - 1;
    for (row, out) in data.chunks_exact(words).zip(horiz.chunks_exact_mut(words)) {
        if last == 0 {
            out[0] = morph_word(fill, row[0], fill, R, DILATE) & tail;
        } else {
            out[0] = morph_word(fill, row[0], row[1], R, DILATE);
            out[last] = morph_word(row[last - 1], row[last], fill, R, DILATE) & tail;
        }
    }
}

/// `out[i] = morph_word(src[i], src[i + 1], src[i + 2])` with the radius known at compile
/// time: constant shifts over three offset slices, which vectorise. The shifts across word
/// pairs are funnel shifts, which LLVM vectorises only with AVX-512 VBMI2 (`vpshldq`).
#[multiversion::multiversion(targets(
    "x86_64+avx512f+avx512vbmi2",
    "x86_64+avx512f",
    "x86_64+avx2"
))]
fn morph_words<const R: u32, const DILATE: bool>(src: &[u64], out: &mut [u64]) {
    let n = out.len();
    let (a, b, c) = (&src[..n], &src[1..n + 1], &src[2..n + 2]);
    for i in 0..n {
        out[i] = morph_word(a[i], b[i], c[i], R, DILATE);
    }
}

/// Unpacks one row. With AVX-512BW a word is a mask register, expanded to 64 bytes in one
/// instruction, far fewer than the shifts of the portable loop.
pub(super) fn unpack_row(src: &[u64], row: &mut [bool]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512bw") {
        #[allow(unsafe_code)]
        // SAFETY: the CPU has AVX-512F and BW, checked just above.
        unsafe {
            unpack_row_avx512(src, row)
        };
        return;
    }
    unpack_row_portable(src, row);
}

/// [`unpack_row`] for CPUs with AVX-512BW.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw")]
fn unpack_row_avx512(src: &[u64], row: &mut [bool]) {
    let full = row.len() / 64;
    let mut chunks = row.chunks_exact_mut(64);
    for (chunk, &w) in (&mut chunks).zip(src) {
        let bytes: [u8; 64] = bytemuck::cast(std::arch::x86_64::_mm512_maskz_set1_epi8(w, 1));
        for (b, &v) in chunk.iter_mut().zip(&bytes) {
            *b = v != 0;
        }
    }
    let rest = chunks.into_remainder();
    if let Some(&w) = src.get(full) {
        for (j, b) in rest.iter_mut().enumerate() {
            *b = (w >> j) & 1 == 1;
        }
    }
}

/// [`unpack_row`] for other CPUs: whole words through fixed-size arrays, which vectorise.
#[multiversion::multiversion(targets("x86_64+avx2"))]
fn unpack_row_portable(src: &[u64], row: &mut [bool]) {
    let full = row.len() / 64;
    let mut chunks = row.chunks_exact_mut(64);
    for (chunk, &w) in (&mut chunks).zip(src) {
        if let Ok(c) = <&mut [bool; 64]>::try_from(chunk) {
            for (j, b) in c.iter_mut().enumerate() {
                *b = (w >> j) & 1 == 1;
            }
        }
    }
    let rest = chunks.into_remainder();
    if let Some(&w) = src.get(full) {
        for (j, b) in rest.iter_mut().enumerate() {
            *b = (w >> j) & 1 == 1;
        }
    }
}
