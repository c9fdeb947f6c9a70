//! The IR hold: contours do not eat the parts of an object whose IR differs from the
//! background, where its edges drown in the sensor's noise.
//!
//! On a noisy sensor a person's head or legs show only weakly as edges: the smoothed
//! gradient of a 15-level contrast under noise of sigma 8 is no stop for the contour, so it
//! eats them. Their IR still differs from the background, and a mean over a few pixels
//! tells it: the 3x3 window mean of `IR - background` has noise `sigma / 3`. The hold is
//! that evidence, per blob:
//!
//! 1. the window mean `m` at each pixel of the blob's box (over the pixels whose background
//!    is known), kept where `|m|` is beyond `ir_hold_sigmas` times its noise;
//! 2. the blob's contrast `C`: the [`CONTRAST_QUANTILE`] of `|m|` over the blob's kept
//!    pixels, and its sign, that of the sum of the means at least that large (a warm object
//!    on a cool ground, or a cold one);
//! 3. the contour's speed is set to 0 where `m` has that sign and is beyond half of `C`: the
//!    half-contrast line is where a blurred outline lies, so the hold keeps an object to its
//!    outline and no farther, and a contour crossing the motion blob's smear is not held one
//!    pixel out, where the window still sees some of the object.
//!
//! The background is the tracker's slow IR model (updated outside the tracked objects;
//! `track/stationary.rs`), so a person who stopped is not learnt into it. Pixels of tracks
//! standing still in the last frame are never held: a moving object's blob that covers a
//! person standing beside it must still shed them. Where the model learnt an object
//! that then left (a ghost), the IR differs from it with the sign opposite to the object's,
//! so the ghost is not held either.
//!
//! The model can still differ from the ground with the object's sign: where it learnt the
//! dark halo around a warm object, the ground, back at its level, is warmer than the model;
//! where it learnt an object before the object was found, the object's pixels are. Held
//! there, the blob trailing the object keeps an island that would become a track of its
//! own. So a region of the evolved mask that touches no object of the last frame
//! ([`IrBackground::unconfirmed`]) is kept only where the contour without the hold finds
//! something too (the segmenter evolves it again for such a blob).

use crate::frame::{FrameView, Rect};

/// Half-width of the window of the means (3x3 pixels).
const RADIUS: usize = 1;
/// Fewest known background pixels in a window for a mean.
const MIN_PIXELS: usize = 4;
/// Quantile of the blob's window means that stands for its contrast: near the top, but
/// not its largest value (noise).
pub(crate) const CONTRAST_QUANTILE: f32 = 0.95;
/// Share of the blob's contrast beyond which a pixel is held: the half-contrast outline.
pub(crate) const CONTRAST_SHARE: f32 = 0.5;

/// The tracker's IR background as the hold reads it, for the frame being segmented.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IrBackground<'a> {
    /// The running mean, row-major `height x width`.
    pub(crate) mean: &'a [f32],
    /// Whether each pixel's mean has been seen free of objects.
    pub(crate) known: &'a [bool],
    /// The sensor's noise as the model measures it.
    pub(crate) sigma: f32,
    /// The last frame's object ids per pixel.
    pub(crate) ids: &'a [u32],
    /// The ids of the tracks standing still in the last frame.
    pub(crate) standing: &'a [u32],
    pub(crate) width: usize,
    pub(crate) height: usize,
}

/// The buffers of one blob's hold, kept from frame to frame.
#[derive(Debug, Clone, Default)]
pub(crate) struct HoldScratch {
    /// `IR - background` and 1 for the known pixels of the box plus the window radius.
    diff: Vec<f32>,
    count: Vec<f32>,
    /// Row sums of `diff` and `count` over the window's width.
    row_diff: Vec<f32>,
    row_count: Vec<f32>,
    /// The window mean at each pixel of the box (NaN where too few pixels or within noise).
    means: Vec<f32>,
    /// The blob's kept means, for the quantile.
    values: Vec<f32>,
}

impl IrBackground<'_> {
    /// Sets `speed` (row-major over `rect`) to 0 at the pixels the hold keeps, judged with
    /// the contrast of the blob `mask` (same layout); `sigmas` is `ir_hold_sigmas`.
    pub(crate) fn stop(
        &self,
        ir: FrameView<'_>,
        rect: Rect,
        mask: &[bool],
        sigmas: f32,
        s: &mut HoldScratch,
        speed: &mut [f32],
    ) {
        let (w, h) = (self.width, self.height);
        if ir.dim() != (h, w) || self.mean.len() != w * h || self.sigma <= 0.0 {
            return;
        }
        // The box plus the window's radius, clipped to the frame.
        let outer = rect.expand_clipped(RADIUS, h, w);
        let (ow, oh) = (outer.width(), outer.height());
        s.diff.clear();
        s.count.clear();
        for y in outer.y0..outer.y1 {
            for x in outer.x0..outer.x1 {
                let i = y * w + x;
                let known = self.known[i];
                s.diff.push(if known {
                    ir.value(y, x) - self.mean[i]
                } else {
                    0.0
                });
                s.count.push(f32::from(u8::from(known)));
            }
        }
        // Window sums, separably: along the rows of the outer box, then down the columns.
        let (rw, rh) = (rect.width(), rect.height());
        let dx = rect.x0 - outer.x0;
        s.row_diff.clear();
        s.row_count.clear();
        for r in 0..oh {
            for x in 0..rw {
                let c = x + dx;
                let (a, b) = (c.saturating_sub(RADIUS), (c + RADIUS + 1).min(ow));
                let row = r * ow;
                s.row_diff.push(s.diff[row + a..row + b].iter().sum());
                s.row_count.push(s.count[row + a..row + b].iter().sum());
            }
        }
        let dy = rect.y0 - outer.y0;
        let limit = sigmas * self.sigma;
        s.means.clear();
        for y in 0..rh {
            let c = y + dy;
            let (a, b) = (c.saturating_sub(RADIUS), (c + RADIUS + 1).min(oh));
            for x in 0..rw {
                let (mut sum, mut n) = (0.0f32, 0.0f32);
                for r in a..b {
                    sum += s.row_diff[r * rw + x];
                    n += s.row_count[r * rw + x];
                }
                let (gy, gx) = (rect.y0 + y, rect.x0 + x);
                let id = self.ids.get(gy * w + gx).copied().unwrap_or(0);
                let standing = id != 0 && self.standing.contains(&id);
                let mean = sum / n.max(1.0);
                s.means.push(
                    if !standing && n >= MIN_PIXELS as f32 && mean.abs() > limit / n.sqrt() {
                        mean
                    } else {
                        f32::NAN
                    },
                );
            }
        }
        s.values.clear();
        s.values.extend(
            s.means
                .iter()
                .zip(mask)
                .filter(|(m, &inside)| inside && m.is_finite())
                .map(|(m, _)| *m),
        );
        if s.values.is_empty() {
            return;
        }
        let k = ((s.values.len() - 1) as f32 * CONTRAST_QUANTILE) as usize;
        let (_, &mut contrast, _) = s
            .values
            .select_nth_unstable_by(k, |a, b| a.abs().total_cmp(&b.abs()));
        let top: f32 = s.values.iter().filter(|v| v.abs() >= contrast.abs()).sum();
        let sign = if top >= 0.0 { 1.0 } else { -1.0 };
        let floor = CONTRAST_SHARE * contrast.abs();
        for (v, &m) in speed.iter_mut().zip(&s.means) {
            // NaN compares false: not held.
            if m * sign > floor {
                *v = 0.0;
            }
        }
    }

    /// Marks in `unconfirmed` (indexed by region label; 0 unused) the regions of the
    /// evolved mask (`regions`, row-major over `rect`) that touch no object of the last
    /// frame: with the hold on they are new, and are kept only where the contour without
    /// the hold also finds something.
    pub(crate) fn unconfirmed(
        &self,
        rect: Rect,
        regions: &[u32],
        n_regions: usize,
        unconfirmed: &mut Vec<bool>,
    ) {
        unconfirmed.clear();
        unconfirmed.resize(n_regions + 1, true);
        unconfirmed[0] = false;
        let (rw, w) = (rect.width().max(1), self.width);
        for (k, &l) in regions.iter().enumerate() {
            let (y, x) = (rect.y0 + k / rw, rect.x0 + k % rw);
            if l != 0 && self.ids.get(y * w + x).is_some_and(|&id| id != 0) {
                unconfirmed[l as usize] = false;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    /// A warm 8 x 20 body (contrast 25) with a 4 x 4 head above it (contrast 15), noise of
    /// sigma 8 on a background of 100, and an 8 x 8 ghost to its left, where the background
    /// model still holds part of an object that left (contrast -15).
    fn scene() -> (Array2<f32>, Vec<f32>, Array2<u8>) {
        let (h, w) = (48, 48);
        // 0 background, 1 body, 2 head, 3 ghost.
        let part = Array2::from_shape_fn((h, w), |(y, x)| match (y, x) {
            (18..38, 24..32) => 1,
            (14..18, 26..30) => 2,
            (26..34, 4..12) => 3,
            _ => 0,
        });
        let mut seed = 7u64;
        let mut noise = || {
            // Sum of uniforms: near-Gaussian, sigma 8.
            (0..12)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (seed >> 40) as f32 / (1u64 << 24) as f32
                })
                .sum::<f32>()
                * 8.0
                - 48.0
        };
        let ir = part.mapv(|p| {
            100.0
                + match p {
                    1 => 25.0,
                    2 => 15.0,
                    _ => 0.0,
                }
        }) + Array2::from_shape_fn((h, w), |_| noise());
        let mean = part
            .iter()
            .map(|&p| if p == 3 { 115.0 } else { 100.0 })
            .collect();
        (ir, mean, part)
    }

    fn held(standing: &[u32], ids: &[u32]) -> (Array2<u8>, Vec<bool>) {
        let (ir, mean, part) = scene();
        let (h, w) = ir.dim();
        let known = vec![true; h * w];
        let bg = IrBackground {
            mean: &mean,
            known: &known,
            sigma: 8.0,
            ids,
            standing,
            width: w,
            height: h,
        };
        // The blob: everything around the body, head and ghost, as a smeared motion mask.
        let rect = Rect {
            y0: 8,
            x0: 0,
            y1: 44,
            x1: 40,
        };
        let mask: Vec<bool> = (rect.y0..rect.y1)
            .flat_map(|y| (rect.x0..rect.x1).map(move |x| (y, x)))
            .map(|(y, x)| (10..42).contains(&y) && (2..38).contains(&x))
            .collect();
        let mut speed = vec![1.0; rect.area()];
        bg.stop(
            FrameView::F32(ir.view()),
            rect,
            &mask,
            3.0,
            &mut HoldScratch::default(),
            &mut speed,
        );
        let held = (rect.y0..rect.y1)
            .flat_map(|y| (rect.x0..rect.x1).map(move |x| (y, x)))
            .zip(&speed)
            .map(|((y, x), &s)| (part[(y, x)], s == 0.0, y, x))
            .fold(
                Array2::zeros((4, 2)),
                |mut n: Array2<u8>, (p, stop, _, _)| {
                    n[(usize::from(p), usize::from(stop))] =
                        n[(usize::from(p), usize::from(stop))].saturating_add(1);
                    n
                },
            );
        (held, speed.iter().map(|&s| s == 0.0).collect())
    }

    #[test]
    fn the_hold_keeps_a_faint_head_in_noise_but_not_the_ground_nor_a_ghost() {
        let ids = vec![0u32; 48 * 48];
        let (n, _) = held(&[], &ids);
        let share = |p: usize| f32::from(n[(p, 1)]) / f32::from(n[(p, 0)] + n[(p, 1)]);
        assert!(share(1) > 0.9, "body held {}", share(1));
        assert!(share(2) > 0.25, "head held {}", share(2));
        assert!(share(0) < 0.05, "ground held {}", share(0));
        assert_eq!(n[(3, 1)], 0, "the ghost has the other sign");
    }

    #[test]
    fn a_standing_track_is_never_held() {
        // The body is a track standing still.
        let (ir, _, part) = scene();
        let ids: Vec<u32> = part.iter().map(|&p| if p == 1 { 5 } else { 0 }).collect();
        drop(ir);
        let (n, _) = held(&[5], &ids);
        assert_eq!(n[(1, 1)], 0, "standing pixels held");
        let (n, _) = held(&[], &ids);
        assert!(n[(1, 1)] > 100, "moving pixels are held");
    }

    #[test]
    fn only_regions_touching_an_object_of_the_last_frame_are_confirmed() {
        // Two regions in a 4 x 6 box at (2, 3): region 1 overlaps object 7 of the last
        // frame by one pixel, region 2 touches nothing.
        let (w, h) = (12, 8);
        let mut ids = vec![0u32; w * h];
        ids[3 * w + 4] = 7;
        let (mean, known) = (vec![0.0; w * h], vec![true; w * h]);
        let bg = IrBackground {
            mean: &mean,
            known: &known,
            sigma: 1.0,
            ids: &ids,
            standing: &[],
            width: w,
            height: h,
        };
        let rect = Rect {
            y0: 2,
            x0: 3,
            y1: 6,
            x1: 9,
        };
        #[rustfmt::skip]
        let regions = [
            0, 0, 0, 0, 2, 2,
            1, 1, 0, 0, 2, 2,
            1, 1, 0, 0, 0, 0,
            0, 0, 0, 0, 0, 0,
        ];
        let mut unconfirmed = Vec::new();
        bg.unconfirmed(rect, &regions, 2, &mut unconfirmed);
        assert_eq!(unconfirmed, [false, false, true]);
    }
}
