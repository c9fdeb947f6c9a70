//! Object features of the regions of `FGR` (Alg. 3 line 5): centroid, area, bounding box,
//! support map, mean IR and mean colour.

use std::collections::HashMap;

use ndarray::ArrayView2;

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

/// The smallest box holding both `a` and `b`.
pub(crate) fn bbox_union(a: &Rect, b: &Rect) -> Rect {
    Rect {
        y0: a.y0.min(b.y0),
        x0: a.x0.min(b.x0),
        y1: a.y1.max(b.y1),
        x1: a.x1.max(b.x1),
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

/// Extracts [`Region`]s from label images, reusing its buffers from frame to frame.
#[derive(Debug, Clone, Default)]
pub struct RegionExtractor {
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
        let w = labels.dim().1;
        self.index.clear();
        self.sums.clear();
        self.boxes.clear();
        self.ids.clear();
        let mut n = 0;
        let (boxes, ids) = (&mut self.boxes, &mut self.ids);
        let (mut last_label, mut last_slot) = (0u32, 0usize);
        for ((y, x), &l) in labels.indexed_iter() {
            if l == 0 {
                continue;
            }
            let slot = if l == last_label {
                last_slot
            } else {
                let slot = *self.index.entry(l).or_insert_with(|| {
                    n += 1;
                    n - 1
                });
                if slot == boxes.len() {
                    boxes.push(Rect {
                        y0: y,
                        x0: x,
                        y1: y + 1,
                        x1: x + 1,
                    });
                    ids.push(l);
                    self.sums.push([0.0; 7]);
                }
                last_label = l;
                last_slot = slot;
                slot
            };
            let b = &mut boxes[slot];
            b.y0 = b.y0.min(y);
            b.x0 = b.x0.min(x);
            b.y1 = b.y1.max(y + 1);
            b.x1 = b.x1.max(x + 1);
            let s = &mut self.sums[slot];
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
        // Regions in increasing label order.
        let order = &mut self.order;
        order.clear();
        order.extend(0..n);
        order.sort_unstable_by_key(|&k| ids[k]);
        out.resize_with(n, Region::default);
        let labels_flat = labels.as_slice();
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
            match labels_flat {
                Some(flat) => region.support.fill_from(boxes[k], w, |i| flat[i] == label),
                None => region
                    .support
                    .fill_from(boxes[k], w, |i| labels[(i / w, i % w)] == label),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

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
