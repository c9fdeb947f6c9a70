//! Marker-controlled watershed by priority flooding (Meyer's algorithm with a hierarchical
//! queue), used to cut a merged object cluster into its members (Alg. 4 line 5).
//!
//! The elevation is quantised to 256 levels, so the queue is 256 FIFO buckets and the flood
//! is linear in the number of pixels. Pixels of one level are taken in arrival order, which
//! makes the fronts advance at equal speed over flat ground: on a flat elevation the result
//! is the geodesic Voronoi partition of the mask around the markers.

use std::collections::VecDeque;

/// Reusable queues of the flood.
#[derive(Debug, Clone, Default)]
pub struct WatershedScratch {
    buckets: Vec<VecDeque<u32>>,
}

/// Floods `mask` from the markers in `labels`.
///
/// All slices are row-major `width x height`. On entry `labels` holds the markers (`> 0`,
/// any number of pixels per label, inside `mask`) and 0 elsewhere; on return every pixel of
/// `mask` connected (4-neighbourhood, through `mask`) to a marker carries the label of the
/// marker whose flood reached it first, the flood going up in `elevation`. Pixels outside
/// `mask`, and mask pixels no marker can reach, keep 0. Markers outside `mask` are kept as
/// given but do not spread.
pub fn watershed(
    elevation: &[u8],
    mask: &[bool],
    width: usize,
    height: usize,
    labels: &mut [u32],
    s: &mut WatershedScratch,
) {
    let n = width * height;
    debug_assert!(elevation.len() >= n && mask.len() >= n && labels.len() >= n);
    if s.buckets.len() != 256 {
        s.buckets = (0..256).map(|_| VecDeque::new()).collect();
    }
    for b in &mut s.buckets {
        b.clear();
    }
    for i in 0..n {
        if labels[i] != 0 && mask[i] {
            s.buckets[elevation[i] as usize].push_back(i as u32);
        }
    }
    let mut level = 0usize;
    while level < 256 {
        let Some(i) = s.buckets[level].pop_front() else {
            level += 1;
            continue;
        };
        let i = i as usize;
        let label = labels[i];
        let (y, x) = (i / width, i % width);
        let mut visit = |j: usize, buckets: &mut Vec<VecDeque<u32>>| {
            if mask[j] && labels[j] == 0 {
                labels[j] = label;
                // The flood never goes down: a lower neighbour joins the current level.
                let p = (elevation[j] as usize).max(level);
                buckets[p].push_back(j as u32);
            }
        };
        if x > 0 {
            visit(i - 1, &mut s.buckets);
        }
        if x + 1 < width {
            visit(i + 1, &mut s.buckets);
        }
        if y > 0 {
            visit(i - width, &mut s.buckets);
        }
        if y + 1 < height {
            visit(i + width, &mut s.buckets);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(elev: &[u8], mask: &[bool], w: usize, h: usize, markers: &[(usize, u32)]) -> Vec<u32> {
        let mut labels = vec![0u32; w * h];
        for &(i, l) in markers {
            labels[i] = l;
        }
        watershed(
            elev,
            mask,
            w,
            h,
            &mut labels,
            &mut WatershedScratch::default(),
        );
        labels
    }

    #[test]
    fn flat_ground_gives_the_voronoi_split() {
        let (w, h) = (21, 5);
        let elev = vec![0u8; w * h];
        let mask = vec![true; w * h];
        let labels = run(&elev, &mask, w, h, &[(2 * w + 2, 1), (2 * w + 18, 2)]);
        for y in 0..h {
            for x in 0..w {
                let l = labels[y * w + x];
                if x < 10 {
                    assert_eq!(l, 1, "({y},{x})");
                } else if x > 10 {
                    assert_eq!(l, 2, "({y},{x})");
                } else {
                    assert!(l == 1 || l == 2);
                }
            }
        }
    }

    #[test]
    fn the_cut_follows_the_ridge_not_the_middle() {
        // Two basins separated by a ridge at column 14, markers at columns 1 and 19: the
        // Voronoi cut would be at 10, the watershed cut is on the ridge.
        let (w, h) = (21, 6);
        let mut elev = vec![10u8; w * h];
        for y in 0..h {
            elev[y * w + 14] = 200;
        }
        let mask = vec![true; w * h];
        let labels = run(&elev, &mask, w, h, &[(w + 1, 1), (w + 19, 2)]);
        for y in 0..h {
            for x in 0..w {
                let want = if x < 14 {
                    1
                } else if x > 14 {
                    2
                } else {
                    0
                };
                if want != 0 {
                    assert_eq!(labels[y * w + x], want, "({y},{x})");
                }
            }
        }
    }

    #[test]
    fn stays_inside_the_mask_and_leaves_unreachable_pixels() {
        let (w, h) = (10, 3);
        let elev = vec![0u8; w * h];
        let mut mask = vec![true; w * h];
        // Column 5 is background: the right part is cut off from the only marker.
        for y in 0..h {
            mask[y * w + 5] = false;
        }
        let labels = run(&elev, &mask, w, h, &[(0, 7)]);
        for y in 0..h {
            for x in 0..w {
                assert_eq!(labels[y * w + x], if x < 5 { 7 } else { 0 });
            }
        }
    }
}
