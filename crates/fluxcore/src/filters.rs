//! 1-D kernels of the flux tensor (Section II-C) and the separable passes that apply them.
//!
//! Kernels are *correlation* weights for offsets `-h..=h`: a derivative kernel `d` satisfies
//! `sum_k d[k] f(x + k) ~ f'(x)`.
//!
//! Sources of the coefficients. The paper uses "optimized filter sets presented by Scharr et
//! al." (refs. \[12\], \[13\] of the paper): derivative/smoothing pairs tuned jointly so that the gradient direction
//! is accurate. For 3 taps these are Scharr's own pair, derivative `[-1, 0, 1] / 2` with
//! cross-smoothing `[3, 10, 3] / 16` (H. Scharr, "Optimale Operatoren in der digitalen
//! Bildverarbeitung", PhD thesis, Heidelberg 2000; the 3x3 Scharr operator). For 5 and 7 taps
//! we use the matched prefilter/derivative pairs optimised by the same criterion in H. Farid
//! and E. P. Simoncelli, "Differentiation of Discrete Multidimensional Signals", IEEE Trans.
//! Image Processing 13(4), 2004, Table I, together with their second-derivative kernels for
//! the temporal `I_tt`. Every kernel is renormalised exactly (smoothing: sum 1; first
//! derivative: first moment 1; second derivative: sum 0, second moment 2), so that the trace
//! is in (input units / pixel / frame)^2 whatever the filter length.

use crate::error::{Error, Result};

/// Tabulated half-kernels `[centre, offset 1, offset 2, ...]` (smoothing, symmetric).
const SMOOTH_3: [f64; 2] = [10.0 / 16.0, 3.0 / 16.0];
const SMOOTH_5: [f64; 3] = [0.439911, 0.249724, 0.030320];
const SMOOTH_7: [f64; 4] = [0.361117, 0.245410, 0.069321, 0.004711];
/// First-derivative half-kernels for offsets `1, 2, ...` (antisymmetric; weight at `+k`).
const DERIV_3: [f64; 1] = [0.5];
const DERIV_5: [f64; 2] = [0.292315, 0.104550];
const DERIV_7: [f64; 3] = [0.193091, 0.125376, 0.018708];
/// Second-derivative half-kernels `[centre, offset 1, ...]` (symmetric).
const DERIV2_3: [f64; 2] = [-2.0, 1.0];
const DERIV2_5: [f64; 3] = [-0.471147, 0.002668, 0.232905];
const DERIV2_7: [f64; 4] = [-0.273118, -0.056554, 0.137778, 0.055336];

/// A 1-D correlation kernel of odd length.
#[derive(Debug, Clone, PartialEq)]
pub struct Kernel {
    /// Weights for offsets `-radius..=radius`.
    pub weights: Vec<f32>,
}

impl Kernel {
    /// Half-width `h` (the kernel spans `-h..=h`).
    pub fn radius(&self) -> usize {
        self.weights.len() / 2
    }

    fn symmetric(half: &[f64]) -> Vec<f64> {
        let h = half.len() - 1;
        (0..=2 * h)
            .map(|i| half[(i as isize - h as isize).unsigned_abs()])
            .collect()
    }

    fn antisymmetric(half: &[f64]) -> Vec<f64> {
        let h = half.len();
        (0..=2 * h)
            .map(|i| {
                let k = i as isize - h as isize;
                match k.cmp(&0) {
                    std::cmp::Ordering::Equal => 0.0,
                    std::cmp::Ordering::Greater => half[k as usize - 1],
                    std::cmp::Ordering::Less => -half[(-k) as usize - 1],
                }
            })
            .collect()
    }

    fn moment(w: &[f64], power: i32) -> f64 {
        let h = (w.len() / 2) as f64;
        w.iter()
            .enumerate()
            .map(|(i, v)| v * (i as f64 - h).powi(power))
            .sum()
    }

    fn from_f64(w: Vec<f64>) -> Self {
        Kernel {
            weights: w.into_iter().map(|v| v as f32).collect(),
        }
    }

    fn check_length(n: usize, what: &str) -> Result<()> {
        if matches!(n, 3 | 5 | 7) {
            Ok(())
        } else {
            Err(Error::Config(format!(
                "{what} must be 3, 5 or 7 (the optimised filter lengths), got {n}"
            )))
        }
    }

    /// Smoothing (cross-smoothing) kernel `p` of length `n` in {3, 5, 7}, sum 1.
    pub fn smoothing(n: usize) -> Result<Self> {
        Self::check_length(n, "filter length")?;
        let mut w = Self::symmetric(match n {
            3 => &SMOOTH_3[..],
            5 => &SMOOTH_5[..],
            _ => &SMOOTH_7[..],
        });
        let s: f64 = w.iter().sum();
        w.iter_mut().for_each(|v| *v /= s);
        Ok(Self::from_f64(w))
    }

    /// First-derivative kernel `d` of length `n` in {3, 5, 7}, first moment 1.
    pub fn derivative(n: usize) -> Result<Self> {
        Self::check_length(n, "filter length")?;
        let mut w = Self::antisymmetric(match n {
            3 => &DERIV_3[..],
            5 => &DERIV_5[..],
            _ => &DERIV_7[..],
        });
        let m = Self::moment(&w, 1);
        w.iter_mut().for_each(|v| *v /= m);
        Ok(Self::from_f64(w))
    }

    /// Second-derivative kernel of length `n` in {3, 5, 7}: sum 0, second moment 2.
    pub fn second_derivative(n: usize) -> Result<Self> {
        Self::check_length(n, "filter length")?;
        let mut w = Self::symmetric(match n {
            3 => &DERIV2_3[..],
            5 => &DERIV2_5[..],
            _ => &DERIV2_7[..],
        });
        let mean = w.iter().sum::<f64>() / w.len() as f64;
        w.iter_mut().for_each(|v| *v -= mean);
        let m = Self::moment(&w, 2) / 2.0;
        w.iter_mut().for_each(|v| *v /= m);
        Ok(Self::from_f64(w))
    }
}

/// Correlates one row with `kernel`, replicating the row's end values (`out.len() == row.len()`).
#[inline(always)]
pub fn correlate_row<const FMA: bool>(row: &[f32], kernel: &[f32], out: &mut [f32]) {
    let n = row.len();
    let h = kernel.len() / 2;
    if n <= 2 * h {
        correlate_clamped(row, kernel, out, 0..n);
        return;
    }
    correlate_valid::<FMA>(row, kernel, &mut out[h..n - h]);
    correlate_clamped(row, kernel, out, (0..h).chain(n - h..n));
}

#[inline(always)]
fn correlate_fixed<const FMA: bool, const K: usize>(
    row: &[f32],
    kernel: &[f32],
    inner: &mut [f32],
) {
    let mut w = [0.0f32; K];
    w.copy_from_slice(&kernel[..K]);
    let n = inner.len();
    let row = &row[..n + K - 1];
    for x in 0..n {
        let mut acc = 0.0;
        for k in 0..K {
            acc = madd::<FMA>(w[k], row[x + k], acc);
        }
        inner[x] = acc;
    }
}

/// Edge pixels: clamp the index (replicate padding).
#[inline(always)]
fn correlate_clamped(
    row: &[f32],
    kernel: &[f32],
    out: &mut [f32],
    xs: impl Iterator<Item = usize>,
) {
    let n = row.len();
    let h = kernel.len() / 2;
    for x in xs {
        out[x] = kernel
            .iter()
            .enumerate()
            .map(|(k, &w)| w * row[(x + k).saturating_sub(h).min(n - 1)])
            .sum();
    }
}

/// `out[x] = sum_k kernel[k] row[x + k]` for `x < out.len()` (`row.len() >= out.len() + K - 1`).
#[inline(always)]
fn correlate_valid<const FMA: bool>(row: &[f32], kernel: &[f32], out: &mut [f32]) {
    match kernel.len() {
        3 => correlate_fixed::<FMA, 3>(row, kernel, out),
        5 => correlate_fixed::<FMA, 5>(row, kernel, out),
        7 => correlate_fixed::<FMA, 7>(row, kernel, out),
        9 => correlate_fixed::<FMA, 9>(row, kernel, out),
        11 => correlate_fixed::<FMA, 11>(row, kernel, out),
        13 => correlate_fixed::<FMA, 13>(row, kernel, out),
        15 => correlate_fixed::<FMA, 15>(row, kernel, out),
        _ => {
            let n = out.len();
            for (o, &v) in out.iter_mut().zip(&row[..n]) {
                *o = kernel[0] * v;
            }
            for (k, &w) in kernel.iter().enumerate().skip(1) {
                for (o, &v) in out.iter_mut().zip(&row[k..n + k]) {
                    *o = madd::<FMA>(w, v, *o);
                }
            }
        }
    }
}

/// `a * b + c`, fused into one instruction when the caller was compiled for FMA (the
/// hot loops are instantiated both ways; see `flux::run_band`).
#[inline(always)]
pub(crate) fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moment(k: &Kernel, p: i32) -> f64 {
        let h = k.radius() as f64;
        k.weights
            .iter()
            .enumerate()
            .map(|(i, &w)| w as f64 * (i as f64 - h).powi(p))
            .sum()
    }

    #[test]
    fn kernels_have_their_moments() -> std::result::Result<(), Box<dyn std::error::Error>> {
        for n in [3, 5, 7] {
            let p = Kernel::smoothing(n)?;
            let d = Kernel::derivative(n)?;
            let d2 = Kernel::second_derivative(n)?;
            assert_eq!(p.weights.len(), n);
            assert!((moment(&p, 0) - 1.0).abs() < 1e-6);
            assert!(moment(&d, 0).abs() < 1e-6);
            assert!((moment(&d, 1) - 1.0).abs() < 1e-6);
            assert!(moment(&d2, 0).abs() < 1e-6);
            assert!((moment(&d2, 2) - 2.0).abs() < 1e-5);
        }
        assert!(Kernel::smoothing(4).is_err());
        assert!(Kernel::derivative(9).is_err());
        Ok(())
    }

    #[test]
    fn derivative_of_a_ramp_is_its_slope() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let row: Vec<f32> = (0..20).map(|x| 3.0 * x as f32 + 1.0).collect();
        for n in [3, 5, 7] {
            let d = Kernel::derivative(n)?;
            let mut out = vec![0.0; 20];
            correlate_row::<false>(&row, &d.weights, &mut out);
            for &v in &out[3..17] {
                assert!((v - 3.0).abs() < 1e-4, "{v}");
            }
        }
        Ok(())
    }

    #[test]
    fn short_rows_are_handled() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let d = Kernel::derivative(7)?;
        let row = [1.0f32, 2.0, 4.0];
        let mut out = [0.0f32; 3];
        correlate_row::<false>(&row, &d.weights, &mut out);
        assert!(out.iter().all(|v| v.is_finite()));
        Ok(())
    }
}
