//! Object features of the regions of `FGR` (Alg. 3 line 5): centroid, area, bounding box,
//! support map, mean IR and mean colour.

use std::collections::HashMap;

use ndarray::ArrayView2;
use rayon::prelude::*;

use crate::frame::{ColorView, FrameView, Rect};

/// The pixels of an object: a mask over its bounding box.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SupportMap {
    /// The box the mask covers.
    pub rect: Rect,
    /// `rect.height() x rect.width()` row-major flags.
    pub pixels: Vec<bool>,
    /// Number of set flags.
    pub area: usize,
}

impl SupportMap {
    /// Whether image pixel `(y, x)` is set.
    #[inline]
    pub fn contains(&self, y: i64, x: i64) -> bool {
        let r = &self.rect;
        if y < r.y0 as i64 || x < r.x0 as i64 || y >= r.y1 as i64 || x >= r.x1 as i64 {
            return false;
        }
        self.pixels[(y as usize - r.y0) * r.width() + (x as usize - r.x0)]
    }

    /// Pixels this map, moved by `(dy, dx)`, shares with `other`.
    pub fn overlap(&self, other: &SupportMap, dy: i64, dx: i64) -> usize {
        let (a, b) = (&self.rect, &other.rect);
        let y0 = (a.y0 as i64 + dy).max(b.y0 as i64);
        let y1 = (a.y1 as i64 + dy).min(b.y1 as i64);
        let x0 = (a.x0 as i64 + dx).max(b.x0 as i64);
        let x1 = (a.x1 as i64 + dx).min(b.x1 as i64);
        if y0 >= y1 || x0 >= x1 {
            return 0;
        }
        let (aw, bw) = (a.width(), b.width());
        let mut n = 0;
        for y in y0..y1 {
            let ra = (y - dy - a.y0 as i64) as usize * aw;
            let rb = (y - b.y0 as i64) as usize * bw;
            let sa = &self.pixels[ra + (x0 - dx - a.x0 as i64) as usize..][..(x1 - x0) as usize];
            let sb = &other.pixels[rb + (x0 - b.x0 as i64) as usize..][..(x1 - x0) as usize];
            n += sa.iter().zip(sb).filter(|(p, q)| **p && **q).count();
        }
        n
    }

    /// Rebuilds the map from the pixels of `rect` (within a `width`-wide image) where
    /// `keep(i)` holds, `i` the image's row-major index.
    pub fn fill_from(&mut self, rect: Rect, width: usize, mut keep: impl FnMut(usize) -> bool) {
        self.rect = rect;
        self.pixels.clear();
        self.area = 0;
        for y in rect.y0..rect.y1 {
            for x in rect.x0..rect.x1 {
                let k = keep(y * width + x);
                self.area += usize::from(k);
                self.pixels.push(k);
            }
        }
    }

    /// Rebuilds the map from the pixels of `rect` that a cut (`cut`, row-major over `rect`,
    /// as [`cut_cluster`](super::cluster::cut_cluster) labels them) gives to `label`,
    /// shrunk to them.
    pub(crate) fn fill_from_cut(&mut self, rect: Rect, cut: &[u32], label: u32) {
        let rw = rect.width();
        self.fill_from(rect, rect.x1, |i| {
            let (y, x) = (i / rect.x1, i % rect.x1);
            cut[(y - rect.y0) * rw + (x - rect.x0)] == label
        });
        self.tighten();
    }

    /// Shrinks `rect` to the set pixels (an empty map keeps an empty rect).
    pub fn tighten(&mut self) {
        let r = self.rect;
        let w = r.width();
        let (mut y0, mut x0, mut y1, mut x1) = (usize::MAX, usize::MAX, 0, 0);
        for (i, &p) in self.pixels.iter().enumerate() {
            if p {
                let (y, x) = (r.y0 + i / w, r.x0 + i % w);
                y0 = y0.min(y);
                x0 = x0.min(x);
                y1 = y1.max(y + 1);
                x1 = x1.max(x + 1);
            }
        }
        if y0 == usize::MAX {
            self.rect = Rect {
                y0: r.y0,
                x0: r.x0,
                y1: r.y0,
                x1: r.x0,
            };
            self.pixels.clear();
            return;
        }
        let tight = Rect { y0, x0, y1, x1 };
        if tight == r {
            return;
        }
        let mut out = Vec::with_capacity(tight.area());
        for y in y0..y1 {
            let row = (y - r.y0) * w;
            out.extend_from_slice(&self.pixels[row + (x0 - r.x0)..row + (x1 - r.x0)]);
        }
        self.rect = tight;
        self.pixels = out;
    }

    /// Centroid `(x, y)` of the set pixels (pixel centres), `None` when empty.
    pub fn centroid(&self) -> Option<(f64, f64)> {
        let w = self.rect.width();
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (i, &p) in self.pixels.iter().enumerate() {
            if p {
                sx += (self.rect.x0 + i % w) as f64;
                sy += (self.rect.y0 + i / w) as f64;
                n += 1;
            }
        }
        (n > 0).then(|| (sx / n as f64, sy / n as f64))
    }
}

/// One region `R_i(t)` of `FGR` and its features.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Region {
    /// Its label in `FGR`.
    pub label: u32,
    /// Pixels.
    pub area: usize,
    /// Centroid `(x, y)` (column, row of the pixel centres).
    pub centroid: (f64, f64),
    /// Bounding box.
    pub bbox: Rect,
    /// Mean IR value (input units).
    pub mean_ir: f32,
    /// Mean (R, G, B) value, when a colour frame was given.
    pub mean_rgb: Option<[f32; 3]>,
    /// Support map: the region's pixels over its bounding box.
    pub support: SupportMap,
}

/// Rows per parallel task of the region extraction.
const BAND_ROWS: usize = 32;
/// Labels tested at once for zero (most of a label image is background).
const ZERO_RUN: usize = 16;

/// One label's box and sums (pixels, x, y, IR, R, G, B) within a band of rows.
#[derive(Debug, Clone)]
struct Partial {
    label: u32,
    bbox: Rect,
    sums: [f64; 7],
}

/// Gathers the labels of `chunk` (whole rows of `w` labels, the first one row `y0`).
fn gather_band(
    parts: &mut Vec<Partial>,
    chunk: &[u32],
    w: usize,
    y0: usize,
    ir: FrameView<'_>,
    rgb: Option<ColorView<'_>>,
) {
    let mut last = usize::MAX;
    for (r, row) in chunk.chunks_exact(w).enumerate() {
        let y = y0 + r;
        for (c, run) in row.chunks(ZERO_RUN).enumerate() {
            if run.iter().fold(0, |a, &l| a | l) == 0 {
                continue;
            }
            for (dx, &l) in run.iter().enumerate() {
                if l == 0 {
                    continue;
                }
                let x = c * ZERO_RUN + dx;
                if parts.get(last).is_none_or(|p| p.label != l) {
                    last = match parts.iter().position(|p| p.label == l) {
                        Some(i) => i,
                        None => {
                            parts.push(Partial {
                                label: l,
                                bbox: Rect {
                                    y0: y,
                                    x0: x,
                                    y1: y + 1,
                                    x1: x + 1,
                                },
                                sums: [0.0; 7],
                            });
                            parts.len() - 1
                        }
                    };
                }
                let p = &mut parts[last];
                let b = &mut p.bbox;
                b.y0 = b.y0.min(y);
                b.x0 = b.x0.min(x);
                b.y1 = b.y1.max(y + 1);
                b.x1 = b.x1.max(x + 1);
                let s = &mut p.sums;
                s[0] += 1.0;
                s[1] += x as f64;
                s[2] += y as f64;
                s[3] += f64::from(ir.value(y, x));
                if let Some(c) = rgb {
                    let v = c.value(y, x);
                    s[4] += f64::from(v[0]);
                    s[5] += f64::from(v[1]);
                    s[6] += f64::from(v[2]);
                }
            }
        }
    }
}

/// Extracts [`Region`]s from label images, reusing its buffers from frame to frame.
#[derive(Debug, Clone, Default)]
pub struct RegionExtractor {
    bands: Vec<Vec<Partial>>,
    index: HashMap<u32, usize>,
    sums: Vec<[f64; 7]>,
    boxes: Vec<Rect>,
    ids: Vec<u32>,
    order: Vec<usize>,
}

impl RegionExtractor {
    /// The regions of `labels` (one per distinct non-zero label, in order of increasing
    /// label) into `out`, whose buffers are reused. `ir` and `rgb` must have the size of
    /// `labels` (checked by the caller).
    pub fn extract(
        &mut self,
        labels: ArrayView2<'_, u32>,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        out: &mut Vec<Region>,
    ) {
        let (h, w) = labels.dim();
        self.index.clear();
        self.sums.clear();
        self.boxes.clear();
        self.ids.clear();
        let Some(flat) = labels.as_slice() else {
            // Not produced by the pipeline (its label images are standard layout).
            let owned = labels.as_standard_layout().into_owned();
            return self.extract(owned.view(), ir, rgb, out);
        };
        if w == 0 || h == 0 {
            out.clear();
            return;
        }
        // Each band of rows gathers its labels' boxes and sums; the bands are then joined
        // in order. The sums are of integers for integer frames: exact in any order.
        self.bands.resize_with(h.div_ceil(BAND_ROWS), Vec::new);
        self.bands
            .par_iter_mut()
            .zip(flat.par_chunks(BAND_ROWS * w))
            .enumerate()
            .for_each(|(b, (parts, chunk))| {
                parts.clear();
                gather_band(parts, chunk, w, b * BAND_ROWS, ir, rgb);
            });
        let mut n = 0;
        for part in self.bands.iter().flatten() {
            let slot = *self.index.entry(part.label).or_insert_with(|| {
                n += 1;
                n - 1
            });
            if slot == self.boxes.len() {
                self.boxes.push(part.bbox);
                self.ids.push(part.label);
                self.sums.push(part.sums);
            } else {
                self.boxes[slot] = self.boxes[slot].union(&part.bbox);
                let s = &mut self.sums[slot];
                for (a, b) in s.iter_mut().zip(part.sums) {
                    *a += b;
                }
            }
        }
        let (boxes, ids) = (&self.boxes, &self.ids);
        // Regions in increasing label order.
        let order = &mut self.order;
        order.clear();
        order.extend(0..n);
        order.sort_unstable_by_key(|&k| ids[k]);
        out.resize_with(n, Region::default);
        for (region, &k) in out.iter_mut().zip(order.iter()) {
            let s = self.sums[k];
            let count = s[0];
            region.label = ids[k];
            region.area = count as usize;
            region.centroid = (s[1] / count, s[2] / count);
            region.bbox = boxes[k];
            region.mean_ir = (s[3] / count) as f32;
            region.mean_rgb = rgb.map(|_| [s[4], s[5], s[6]].map(|v| (v / count) as f32));
            let label = ids[k];
            region.support.fill_from(boxes[k], w, |i| flat[i] == label);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

    /// Regions that cross the bands of rows, come back in a later band, share bands and
    /// rows, and sit in a transposed (not standard layout) label image: the features are
    /// those counted pixel by pixel.
    #[test]
    fn regions_across_bands_match_a_pixel_count() {
        let (h, w) = (3 * BAND_ROWS + 5, 2 * ZERO_RUN + 7);
        let label_at = |y: usize, x: usize| -> u32 {
            if (y * 7 + x * 3).is_multiple_of(11) {
                9 // scattered over every band
            } else if (BAND_ROWS - 3..BAND_ROWS + 4).contains(&y) && x < w / 2 {
                4 // across the first band boundary
            } else if y % (BAND_ROWS + 1) < 2 && x > w / 2 {
                7 // thin stripes in several bands
            } else {
                0
            }
        };
        let labels = Array2::from_shape_fn((h, w), |(y, x)| label_at(y, x));
        let ir = Array2::from_shape_fn((h, w), |(y, x)| ((y * 31 + x * 17) % 251) as u16);
        let transposed = labels.t().to_owned();
        let views = [labels.view(), transposed.t()];
        for view in views {
            let mut out = Vec::new();
            RegionExtractor::default().extract(view, FrameView::U16(ir.view()), None, &mut out);
            assert_eq!(
                out.iter().map(|r| r.label).collect::<Vec<_>>(),
                [4, 7, 9],
                "{:?}",
                view.strides()
            );
            for r in &out {
                let pixels: Vec<(usize, usize)> = (0..h)
                    .flat_map(|y| (0..w).map(move |x| (y, x)))
                    .filter(|&(y, x)| label_at(y, x) == r.label)
                    .collect();
                let n = pixels.len() as f64;
                assert_eq!(r.area, pixels.len());
                let cx = pixels.iter().map(|p| p.1 as f64).sum::<f64>() / n;
                let cy = pixels.iter().map(|p| p.0 as f64).sum::<f64>() / n;
                assert_eq!(r.centroid, (cx, cy));
                let mean = pixels.iter().map(|&p| f64::from(ir[p])).sum::<f64>() / n;
                assert!((f64::from(r.mean_ir) - mean).abs() < 1e-3);
                let bbox = Rect {
                    y0: pixels.iter().map(|p| p.0).min().unwrap_or(0),
                    x0: pixels.iter().map(|p| p.1).min().unwrap_or(0),
                    y1: pixels.iter().map(|p| p.0 + 1).max().unwrap_or(0),
                    x1: pixels.iter().map(|p| p.1 + 1).max().unwrap_or(0),
                };
                assert_eq!(r.bbox, bbox);
                assert_eq!(r.support.area, pixels.len());
                assert!(pixels
                    .iter()
                    .all(|&(y, x)| r.support.contains(y as i64, x as i64)));
            }
        }
    }

    #[test]
    fn features_of_two_regions() {
        let mut labels = Array2::<u32>::zeros((10, 12));
        let mut ir = Array2::<u8>::zeros((10, 12));
        let mut rgb = Array3::<u8>::zeros((10, 12, 3));
        for y in 2..5 {
            for x in 1..4 {
                labels[(y, x)] = 5;
                ir[(y, x)] = 100;
                rgb[(y, x, 1)] = 30;
            }
        }
        for y in 6..9 {
            for x in 8..10 {
                labels[(y, x)] = 2;
                ir[(y, x)] = if x == 8 { 10 } else { 20 };
            }
        }
        let mut out = Vec::new();
        RegionExtractor::default().extract(
            labels.view(),
            FrameView::U8(ir.view()),
            Some(ColorView::U8(rgb.view())),
            &mut out,
        );
        assert_eq!(out.len(), 2);
        let (a, b) = (&out[0], &out[1]);
        assert_eq!((a.label, a.area), (2, 6));
        assert_eq!(a.centroid, (8.5, 7.0));
        assert_eq!(
            a.bbox,
            Rect {
                y0: 6,
                x0: 8,
                y1: 9,
                x1: 10
            }
        );
        assert!((a.mean_ir - 15.0).abs() < 1e-6);
        assert_eq!((b.label, b.area), (5, 9));
        assert_eq!(b.mean_rgb, Some([0.0, 30.0, 0.0]));
        assert_eq!(b.support.area, 9);
        assert!(b.support.contains(3, 2) && !b.support.contains(5, 2));
        // Moved by one row, 6 of the 9 pixels still overlap.
        assert_eq!(b.support.overlap(&b.support, 1, 0), 6);
        assert_eq!(b.support.overlap(&a.support, 0, 0), 0);
    }
}
