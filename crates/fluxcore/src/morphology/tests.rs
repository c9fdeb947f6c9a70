//! The packed implementation against naive pixel-by-pixel oracles.

use super::*;
use ndarray::{Array2, ShapeBuilder};
use proptest::prelude::*;
use std::collections::VecDeque;

fn from_str(rows: &[&str]) -> Array2<bool> {
    let w = rows[0].len();
    Array2::from_shape_fn((rows.len(), w), |(y, x)| rows[y].as_bytes()[x] == b'#')
}

fn grid(bits: &[bool], w: usize, h: usize) -> Array2<bool> {
    Array2::from_shape_fn((h, w), |(y, x)| bits[y * w + x])
}

/// Square dilation (`dilate`) or erosion; outside pixels never count.
fn naive_morph(m: &Array2<bool>, r: usize, dilate: bool) -> Array2<bool> {
    let (h, w) = m.dim();
    Array2::from_shape_fn((h, w), |(y, x)| {
        let ys = y.saturating_sub(r)..=(y + r).min(h - 1);
        let mut window =
            ys.flat_map(|yy| (x.saturating_sub(r)..=(x + r).min(w - 1)).map(move |xx| (yy, xx)));
        if dilate {
            window.any(|p| m[p])
        } else {
            window.all(|p| m[p])
        }
    })
}

/// Components of the pixels equal to `value` by breadth-first search, numbered in row-major
/// order of their first pixel; `labels` 0 elsewhere.
fn naive_components(m: &Array2<bool>, value: bool, diagonal: bool) -> (Array2<u32>, Vec<usize>) {
    let (h, w) = m.dim();
    let mut labels = Array2::<u32>::zeros((h, w));
    let mut areas = vec![0];
    for start in ndarray::indices((h, w)) {
        if m[start] != value || labels[start] != 0 {
            continue;
        }
        let id = areas.len() as u32;
        areas.push(0);
        labels[start] = id;
        let mut queue = VecDeque::from([start]);
        while let Some((y, x)) = queue.pop_front() {
            areas[id as usize] += 1;
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    if (dy == 0 && dx == 0) || (!diagonal && dy != 0 && dx != 0) {
                        continue;
                    }
                    let (yy, xx) = (y as isize + dy, x as isize + dx);
                    if yy < 0 || xx < 0 || yy as usize >= h || xx as usize >= w {
                        continue;
                    }
                    let q = (yy as usize, xx as usize);
                    if m[q] == value && labels[q] == 0 {
                        labels[q] = id;
                        queue.push_back(q);
                    }
                }
            }
        }
    }
    (labels, areas)
}

fn naive_fill(m: &Array2<bool>) -> Array2<bool> {
    let (h, w) = m.dim();
    let (labels, _) = naive_components(m, false, false);
    let mut border = vec![false; labels.iter().max().map_or(0, |&l| l as usize + 1)];
    for ((y, x), &l) in labels.indexed_iter() {
        if y == 0 || x == 0 || y == h - 1 || x == w - 1 {
            border[l as usize] = true;
        }
    }
    Array2::from_shape_fn((h, w), |p| m[p] || !border[labels[p] as usize])
}

fn naive_remove_small(m: &Array2<bool>, min_area: usize) -> Array2<bool> {
    let (labels, areas) = naive_components(m, true, true);
    labels.mapv(|l| l > 0 && areas[l as usize] >= min_area)
}

#[test]
fn ring_hole_is_filled_but_border_notch_is_not() {
    let mut m = from_str(&[
        ".......", //
        ".###...", //
        ".#.#...", //
        ".###.#.", //
        ".....#.", //
        "....#.#", //
    ]);
    fill_holes(m.view_mut(), &mut MorphScratch::default());
    assert!(m[[2, 2]]);
    assert!(!m[[5, 5]]); // touches the bottom border
    assert!(!m[[0, 0]]);
}

#[test]
fn small_regions_go_diagonal_counts() {
    let mut m = from_str(&[
        "#.....", //
        ".#..##", //
        "......", //
    ]);
    let mut s = MorphScratch::default();
    remove_small_regions(m.view_mut(), 2, &mut s);
    assert!(m[[0, 0]] && m[[1, 1]]); // diagonal pair = one region of 2
    assert!(m[[1, 4]] && m[[1, 5]]);
    remove_small_regions(m.view_mut(), 3, &mut s);
    assert!(m.iter().all(|&v| !v));
}

#[test]
fn closing_joins_a_gap_and_keeps_border_objects() {
    let mut m = from_str(&[
        "##.##...", //
        "##.##...", //
        "........", //
    ]);
    close_square(m.view_mut(), 1, &mut MorphScratch::default());
    assert!(m[[0, 2]] && m[[1, 2]]);
    assert!(m[[0, 0]]); // not eroded from outside
    assert!(!m[[2, 7]]);
}

#[test]
fn labels_of_another_shape_are_an_error() {
    let m = Array2::from_elem((4, 6), true);
    let mut labels = Array2::zeros((6, 4));
    let e = label_components(m.view(), labels.view_mut(), &mut MorphScratch::default());
    assert!(
        matches!(e, Err(Error::ArrayShape { got_height: 6, .. })),
        "{e:?}"
    );
}

#[test]
fn column_major_views_give_the_same_results() {
    let bits: Vec<bool> = (0..13 * 9).map(|i| (i * 7 + i / 13) % 5 < 2).collect();
    let m = grid(&bits, 13, 9);
    let mut f = Array2::from_elem((9, 13).f(), false);
    f.assign(&m);
    let mut s = MorphScratch::default();
    let (mut want, mut got) = (Array2::zeros((9, 13)), Array2::zeros((9, 13).f()));
    let n = label_components(m.view(), want.view_mut(), &mut s).unwrap();
    assert_eq!(
        label_components(f.view(), got.view_mut(), &mut s).unwrap(),
        n
    );
    assert_eq!(want, got);
    let mut c = m.clone();
    postprocess_mask(c.view_mut(), 1, true, 3, &mut s);
    postprocess_mask(f.view_mut(), 1, true, 3, &mut s);
    assert_eq!(c, f);
}

proptest! {
    #[test]
    fn postprocess_equals_the_three_naive_steps(
        // Denser masks have holes, and islands inside them.
        bits in prop_oneof![Just(0.3), Just(0.55), Just(0.7)].prop_flat_map(|p| {
            proptest::collection::vec(proptest::bool::weighted(p), 70 * 9)
        }),
        w in prop_oneof![Just(70usize), Just(64), Just(7), Just(130), Just(2), Just(210), Just(630)],
        r in prop_oneof![0usize..4, Just(5), Just(70)],
        fill in any::<bool>(),
        min_area in prop_oneof![0usize..12, 12usize..60],
    ) {
        let h = bits.len() / w;
        let m = grid(&bits, w, h);
        let mut want = if r == 0 { m.clone() } else { naive_morph(&naive_morph(&m, r, true), r, false) };
        if fill {
            want = naive_fill(&want);
        }
        want = naive_remove_small(&want, min_area.max(1));
        let mut s = MorphScratch::default();
        let mut steps = m.clone();
        close_square(steps.view_mut(), r, &mut s);
        if fill {
            fill_holes(steps.view_mut(), &mut s);
        }
        remove_small_regions(steps.view_mut(), min_area, &mut s);
        prop_assert_eq!(&steps, &want);
        let mut once = m.clone();
        postprocess_mask(once.view_mut(), r, fill, min_area, &mut s);
        prop_assert_eq!(&once, &want);
    }

    #[test]
    fn dilation_and_erosion_match_naive(
        bits in proptest::collection::vec(any::<bool>(), 60 * 7),
        w in prop_oneof![Just(10usize), Just(60), Just(70), Just(140)],
        r in prop_oneof![0usize..4, Just(64), Just(130)],
    ) {
        let m = grid(&bits, w, bits.len() / w);
        let mut s = MorphScratch::default();
        let mut d = m.clone();
        dilate_square(d.view_mut(), r, &mut s);
        prop_assert_eq!(&d, &naive_morph(&m, r, true));
        let mut e = m.clone();
        erode_square(e.view_mut(), r, &mut s);
        prop_assert_eq!(&e, &naive_morph(&m, r, false));
    }

    #[test]
    fn packed_filter_then_dilation_matches_naive(
        bits in prop_oneof![Just(0.1), Just(0.4)].prop_flat_map(|p| {
            proptest::collection::vec(proptest::bool::weighted(p), 70 * 9)
        }),
        w in prop_oneof![Just(70usize), Just(64), Just(7), Just(130), Just(630)],
        r in prop_oneof![0usize..3, Just(64)],
        min_area in 0usize..20,
    ) {
        let h = bits.len() / w;
        let m = grid(&bits, w, h);
        let want = naive_morph(&naive_remove_small(&m, min_area.max(1)), r, true);
        let mut s = MorphScratch::default();
        let mut packed = Vec::new();
        pack_mask(m.as_slice().unwrap_or(&[]), w, h, &mut packed);
        remove_small_then_dilate_packed(&mut packed, w, h, min_area, r, &mut s);
        // The bits past the width stay clear.
        let words = packed_words(w);
        if w % 64 != 0 {
            let past = !((1u64 << (w % 64)) - 1);
            prop_assert!(packed.chunks(words).all(|row| row[words - 1] & past == 0));
        }
        let mut got = vec![false; w * h];
        unpack(&packed, w, h, &mut got);
        prop_assert_eq!(got.as_slice(), want.as_slice().unwrap_or(&[]));
    }

    #[test]
    fn labels_match_naive(
        bits in proptest::collection::vec(any::<bool>(), 80 * 3),
        w in prop_oneof![Just(10usize), Just(80), Just(3)],
    ) {
        let m = grid(&bits, w, bits.len() / w);
        let mut labels = Array2::zeros(m.dim());
        let n = label_components(m.view(), labels.view_mut(), &mut MorphScratch::default()).unwrap();
        let (want, areas) = naive_components(&m, true, true);
        prop_assert_eq!(n as usize, areas.len() - 1);
        prop_assert_eq!(labels, want);
    }
}
