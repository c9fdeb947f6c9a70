//! [`moving_pattern`]: the small single-channel stand-in sequence (kept for the demo and
//! the tests that use it).

use ndarray::{Array2, Array3};

use super::{splitmix64, REF_HEIGHT, REF_WIDTH};

/// Mean grey level of the background.
const BASE_LEVEL: f64 = 110.0;
/// Peak amplitude of the static "hot spots" added to the background.
const HOT_SPOT_LEVEL: f64 = 50.0;
/// Standard deviation of the per-frame noise, in grey levels.
const NOISE_SIGMA: f64 = 2.0;

/// Generates a `n_frames x height x width` 8-bit sequence and its ground-truth object mask.
///
/// The scene, in grey levels:
/// - a static background: a smooth low-frequency pattern (`110 +- 20`) plus four static
///   Gaussian "hot spots" (`+50` at their centre) that never move;
/// - per-frame noise with a standard deviation of 2 grey levels (a sum of four uniforms, so
///   bounded by +-7), drawn from a counter-based splitmix64 generator keyed by
///   `(seed, frame, row, column)`;
/// - three moving objects, each drawn as `background + contrast`, later ones occluding
///   earlier ones:
///   1. a `12 x 30` (width x height) rectangle moving right at 1 px/frame, contrast `+60`;
///   2. a `12 x 30` rectangle moving left at 2 px/frame, contrast `-50`;
///   3. a disc of radius 8 moving diagonally at 1.5 px/frame, contrast `+45`.
///
///   Sizes are for `320 x 240` and scale with the frame size (at least 1 px); speeds are in
///   pixels per frame whatever the size. Objects bounce off the frame borders, so they stay
///   in view however long the sequence is.
///
/// The levels are chosen so that no pixel clips at 0 or 255: wherever the mask is `true` the
/// video differs from the background-only render, and nowhere else.
///
/// Only the noise depends on `seed`; the background, the motion and hence the mask are the
/// same for every seed. The output is identical on every platform for the same arguments.
///
/// Zero sizes are not an error: if any of `n_frames`, `height`, `width` is 0 the result is a
/// pair of empty arrays of that shape.
pub fn moving_pattern(
    n_frames: usize,
    height: usize,
    width: usize,
    seed: u64,
) -> (Array3<u8>, Array3<bool>) {
    render(n_frames, height, width, seed, true)
}

/// Renders the sequence, with or without the objects (the background-only render keeps the
/// same noise, so it differs from the full render exactly on the objects).
fn render(
    n_frames: usize,
    height: usize,
    width: usize,
    seed: u64,
    with_objects: bool,
) -> (Array3<u8>, Array3<bool>) {
    let shape = (n_frames, height, width);
    let mut video = Array3::<u8>::zeros(shape);
    let mut mask = Array3::<bool>::from_elem(shape, false);
    if n_frames == 0 || height == 0 || width == 0 {
        return (video, mask);
    }
    let background = background(height, width);
    let objects = Pattern::new(height, width);
    // Contrast of the topmost object at each pixel of the current frame (0 = none).
    let mut contrast = Array2::<f64>::zeros((height, width));
    let mut inside = Array2::<bool>::from_elem((height, width), false);
    for t in 0..n_frames {
        contrast.fill(0.0);
        inside.fill(false);
        if with_objects {
            objects.paint(t, &mut contrast, &mut inside);
        }
        let frame_key = splitmix64(seed ^ splitmix64(t as u64));
        for y in 0..height {
            for x in 0..width {
                let key = frame_key ^ splitmix64(((y as u64) << 32) | x as u64);
                let v = background[[y, x]] + noise(key) + contrast[[y, x]];
                video[[t, y, x]] = v.round().clamp(0.0, 255.0) as u8;
                mask[[t, y, x]] = inside[[y, x]];
            }
        }
    }
    (video, mask)
}

/// The static background: low-frequency pattern plus hot spots, before noise.
fn background(height: usize, width: usize) -> Array2<f64> {
    use std::f64::consts::TAU;
    let (h, w) = (height as f64, width as f64);
    let scale = (w / REF_WIDTH).min(h / REF_HEIGHT);
    // Hot spots at fixed relative positions, radius (sigma) ~4 px at 320x240.
    let spots = [(0.15, 0.2), (0.85, 0.15), (0.7, 0.8), (0.25, 0.85)];
    let sigma = (4.0 * scale).max(0.75);
    Array2::from_shape_fn((height, width), |(y, x)| {
        let (fx, fy) = ((x as f64 + 0.5) / w, (y as f64 + 0.5) / h);
        let mut v = BASE_LEVEL
            + 10.0 * (TAU * (1.3 * fx + 0.2)).sin() * (TAU * (0.7 * fy)).cos()
            + 10.0 * (TAU * (0.9 * fx + 1.1 * fy + 0.4)).sin();
        for &(sx, sy) in &spots {
            let dx = x as f64 + 0.5 - sx * w;
            let dy = y as f64 + 0.5 - sy * h;
            v += HOT_SPOT_LEVEL * (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp();
        }
        v
    })
}

/// Approximately Gaussian noise with standard deviation [`NOISE_SIGMA`] from one 64-bit key:
/// the sum of four 16-bit uniforms (Irwin-Hall), bounded by `+- 2 sqrt(3) sigma`.
fn noise(key: u64) -> f64 {
    let bits = splitmix64(key);
    let sum: f64 = (0..4)
        .map(|k| ((bits >> (16 * k)) & 0xffff) as f64 / 65536.0 - 0.5)
        .sum();
    // Var of one uniform on [-1/2, 1/2) is 1/12, so the sum of four has sigma 1/sqrt(3).
    sum * NOISE_SIGMA * 3f64.sqrt()
}

/// Position along one axis bouncing between 0 and `span` (triangle wave).
fn bounce(start: f64, velocity: f64, t: f64, span: f64) -> f64 {
    if span <= 0.0 {
        return 0.0;
    }
    let p = (start + velocity * t).rem_euclid(2.0 * span);
    if p > span {
        2.0 * span - p
    } else {
        p
    }
}

/// The three moving objects of [`moving_pattern`].
struct Pattern {
    height: usize,
    width: usize,
    rect_w: f64,
    rect_h: f64,
    radius: f64,
}

impl Pattern {
    fn new(height: usize, width: usize) -> Self {
        let (sx, sy) = (width as f64 / REF_WIDTH, height as f64 / REF_HEIGHT);
        Pattern {
            height,
            width,
            rect_w: (12.0 * sx).round().max(1.0),
            rect_h: (30.0 * sy).round().max(1.0),
            radius: (8.0 * sx.min(sy)).max(1.0),
        }
    }

    /// Paints frame `t`'s objects: `contrast` gets the topmost object's contrast, `inside`
    /// marks every object pixel.
    fn paint(&self, t: usize, contrast: &mut Array2<f64>, inside: &mut Array2<bool>) {
        let (w, h) = (self.width as f64, self.height as f64);
        let t = t as f64;
        let span_x = (w - self.rect_w).max(0.0);
        // Rectangle 1: left to right at 1 px/frame, contrast +60.
        let x1 = bounce(0.1 * span_x, 1.0, t, span_x);
        let y1 = (0.62 * h - self.rect_h / 2.0).max(0.0);
        self.rect(x1, y1, 60.0, contrast, inside);
        // Rectangle 2: right to left at 2 px/frame, contrast -50.
        let x2 = bounce(0.9 * span_x, -2.0, t, span_x);
        let y2 = (0.3 * h - self.rect_h / 2.0).max(0.0);
        self.rect(x2, y2, -50.0, contrast, inside);
        // Disc: diagonal at 1.5 px/frame, contrast +45.
        let v = 1.5 / std::f64::consts::SQRT_2;
        let r = self.radius;
        let cx = r + bounce(0.3 * (w - 2.0 * r), v, t, (w - 2.0 * r).max(0.0));
        let cy = r + bounce(0.1 * (h - 2.0 * r), v, t, (h - 2.0 * r).max(0.0));
        for y in 0..self.height {
            let dy = y as f64 + 0.5 - cy;
            if dy.abs() > r {
                continue;
            }
            for x in 0..self.width {
                let dx = x as f64 + 0.5 - cx;
                if dx * dx + dy * dy <= r * r {
                    contrast[[y, x]] = 45.0;
                    inside[[y, x]] = true;
                }
            }
        }
    }

    /// Paints the rectangle whose top-left corner is at `(x0, y0)` (pixel centres inside).
    fn rect(
        &self,
        x0: f64,
        y0: f64,
        level: f64,
        contrast: &mut Array2<f64>,
        inside: &mut Array2<bool>,
    ) {
        let xs = (x0.round() as usize).min(self.width);
        let ys = (y0.round() as usize).min(self.height);
        let xe = (xs + self.rect_w as usize).min(self.width);
        let ye = (ys + self.rect_h as usize).min(self.height);
        for y in ys..ye {
            for x in xs..xe {
                contrast[[y, x]] = level;
                inside[[y, x]] = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Axis;

    #[test]
    fn deterministic_for_a_seed() {
        let a = moving_pattern(6, 48, 64, 7);
        let b = moving_pattern(6, 48, 64, 7);
        assert_eq!(a, b);
        assert_eq!(a.0.dim(), (6, 48, 64));
        assert_eq!(a.1.dim(), (6, 48, 64));
    }

    #[test]
    fn seeds_differ_in_the_noise_only() {
        let (va, ma) = moving_pattern(4, 48, 64, 1);
        let (vb, mb) = moving_pattern(4, 48, 64, 2);
        assert_eq!(ma, mb, "the motion does not depend on the seed");
        let differing = va.iter().zip(vb.iter()).filter(|(a, b)| a != b).count();
        assert!(differing > va.len() / 2, "only {differing} pixels differ");
        // ... but only by noise: at most 2 * 7 grey levels.
        assert!(va
            .iter()
            .zip(vb.iter())
            .all(|(&a, &b)| (i16::from(a) - i16::from(b)).abs() <= 14));
    }

    #[test]
    fn noise_has_about_the_stated_sigma() {
        let n = 20_000;
        let samples: Vec<f64> = (0..n).map(|i| noise(splitmix64(i))).collect();
        let mean = samples.iter().sum::<f64>() / n as f64;
        let var = samples.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.1, "mean {mean}");
        assert!(
            (var.sqrt() - NOISE_SIGMA).abs() < 0.1,
            "sigma {}",
            var.sqrt()
        );
    }

    #[test]
    fn mask_is_where_the_video_differs_from_the_background_only_render() {
        for (t, h, w) in [(30, 240, 320), (12, 64, 96), (5, 7, 5)] {
            let (video, mask) = moving_pattern(t, h, w, 42);
            let (bg, bg_mask) = render(t, h, w, 42, false);
            assert!(bg_mask.iter().all(|&m| !m));
            for ((&v, &b), &m) in video.iter().zip(bg.iter()).zip(mask.iter()) {
                assert_eq!(v != b, m, "size {h}x{w}");
            }
            // Each frame holds some object pixels, and not too many.
            for f in 0..t {
                let n = mask.index_axis(Axis(0), f).iter().filter(|&&m| m).count();
                assert!(n > 0 && n < h * w / 2, "frame {f}: {n} object pixels");
            }
        }
    }

    #[test]
    fn objects_move_at_the_stated_speeds() {
        let (_, mask) = moving_pattern(11, 240, 320, 0);
        let row_cols =
            |f: usize, y: usize| -> Vec<usize> { (0..320).filter(|&x| mask[[f, y, x]]).collect() };
        // Rectangle 1 spans rows 0.62*240 +- 15 (centre row 148); rectangle 2 row 72.
        let r1_0 = row_cols(0, 150);
        let r1_10 = row_cols(10, 150);
        assert_eq!(r1_0.len(), 12);
        assert_eq!(r1_10[0], r1_0[0] + 10);
        let r2_0 = row_cols(0, 60);
        let r2_10 = row_cols(10, 60);
        assert_eq!(r2_0.len(), 12);
        assert_eq!(r2_10[0] + 20, r2_0[0]);
    }

    #[test]
    fn static_parts_never_change_beyond_noise() {
        let (video, mask) = moving_pattern(20, 60, 80, 3);
        let first = video.index_axis(Axis(0), 0);
        for f in 1..20 {
            for ((y, x), &v) in video.index_axis(Axis(0), f).indexed_iter() {
                if !mask[[f, y, x]] && !mask[[0, y, x]] {
                    assert!((i16::from(v) - i16::from(first[[y, x]])).abs() <= 14);
                }
            }
        }
    }

    #[test]
    fn zero_sizes_give_empty_arrays() {
        for (t, h, w) in [(0, 10, 10), (3, 0, 10), (3, 10, 0), (0, 0, 0)] {
            let (v, m) = moving_pattern(t, h, w, 1);
            assert_eq!(v.dim(), (t, h, w));
            assert_eq!(m.dim(), (t, h, w));
        }
        // Tiny frames do not panic either.
        let (v, m) = moving_pattern(3, 1, 1, 1);
        assert_eq!((v.len(), m.len()), (3, 3));
    }
}
