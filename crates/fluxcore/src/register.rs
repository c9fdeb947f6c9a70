//! IR ↔ RGB registration by a homography (the paper's Section IV registers its two sensors
//! with one, found from hand-picked point pairs).
//!
//! A [`Homography`] maps RGB pixel coordinates to IR pixel coordinates: `(x, y)` with
//! `x` the column and `y` the row, 0-based, pixel centres at integer coordinates. The
//! colour frame is brought onto the IR grid by [`warp_rgb_into`]: every IR pixel is mapped
//! back into the RGB frame and sampled there bilinearly, rows in parallel, into a buffer the
//! caller keeps from frame to frame.
//!
//! # Outside the colour frame
//! An IR pixel whose point falls outside the RGB frame (beyond half a pixel from its border
//! pixels' centres) takes the value of the nearest RGB border pixel: no artificial edge
//! appears where the colour field of view ends, and that border changes in time only where
//! the scene at the border does. [`coverage`] marks the IR pixels that do see the colour
//! frame; the [`Pipeline`](crate::Pipeline) lets visible motion join the motion mask only
//! there and takes the colour edge indicator as flat (`g_RGB = 1`, so `g_F = g_IR`)
//! elsewhere, so the extended border is never evidence of motion or of an outline.
//!
//! [`estimate_homography`] finds a homography from four or more point pairs: the normalised
//! direct linear transform (Hartley's normalisation of both point sets, the null vector of
//! the DLT system by SVD; least squares in the algebraic error with more than four pairs).

use std::fmt;

use nalgebra::{DMatrix, Matrix3};
use ndarray::{Array2, Array3, ArrayView3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dispatch;
use crate::error::{Error, Result};
use crate::frame::{ColorView, OwnedColor, Pixel};

/// A matrix whose smallest singular value is below this fraction of its largest is
/// singular (in f64, a well-posed homography of camera images is some 1e-8 at worst).
const SINGULAR: f64 = 1e-12;

/// A 3x3 homography mapping RGB pixel coordinates to IR pixel coordinates (the module
/// docs), with its inverse.
///
/// In a config (TOML `homography = [[a, b, c], [d, e, f], [g, h, i]]`) and in text files
/// (three lines of three numbers, see [`FromStr`](std::str::FromStr)) it is its matrix, row
/// by row.
///
/// ```rust
/// use fluxcore::register::Homography;
///
/// // The RGB camera sees the scene at twice the IR resolution, shifted by (4, -2) IR pixels.
/// let h: Homography = "0.5 0 4\n0 0.5 -2\n0 0 1".parse()?;
/// assert_eq!(h.map(100.0, 60.0), Some((54.0, 28.0)));
/// let back = h.map_inverse(54.0, 28.0);
/// assert!(back.is_some_and(|(x, y)| (x - 100.0).abs() < 1e-9 && (y - 60.0).abs() < 1e-9));
/// assert!("1 0 0\n0 1 0".parse::<Homography>().is_err());
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "[[f64; 3]; 3]", into = "[[f64; 3]; 3]")]
pub struct Homography {
    m: [[f64; 3]; 3],
    inv: [[f64; 3]; 3],
}

fn to_na(m: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}

fn from_na(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)]))
}

/// `m (x, y, 1)` dehomogenised; `None` on the line at infinity.
#[inline]
fn project(m: &[[f64; 3]; 3], x: f64, y: f64) -> Option<(f64, f64)> {
    let w = m[2][0] * x + m[2][1] * y + m[2][2];
    let u = (m[0][0] * x + m[0][1] * y + m[0][2]) / w;
    let v = (m[1][0] * x + m[1][1] * y + m[1][2]) / w;
    (w != 0.0 && u.is_finite() && v.is_finite()).then_some((u, v))
}

impl Homography {
    /// The homography of a matrix (row by row).
    ///
    /// # Errors
    /// [`Error::Homography`] for a non-finite entry or a singular matrix.
    pub fn new(m: [[f64; 3]; 3]) -> Result<Self> {
        for (r, row) in m.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(Error::Homography(format!(
                        "entry ({}, {}) is {v}; every entry must be a finite number",
                        r + 1,
                        c + 1
                    )));
                }
            }
        }
        let a = to_na(&m);
        let sv = a.singular_values();
        let (lo, hi) = (sv.min(), sv.max());
        if !(hi > 0.0 && lo > SINGULAR * hi) {
            return Err(Error::Homography(format!(
                "the matrix is singular (singular values {:.3e}, {:.3e}, {:.3e}); it cannot \
                 map one image onto another",
                sv[0], sv[1], sv[2]
            )));
        }
        let inv = a
            .try_inverse()
            .ok_or_else(|| Error::Homography("the matrix is singular".into()))?;
        Ok(Homography {
            m,
            inv: from_na(&inv),
        })
    }

    /// The identity (registered frames of the same size).
    pub fn identity() -> Self {
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        Homography { m: id, inv: id }
    }

    /// The matrix, row by row (RGB to IR).
    pub fn matrix(&self) -> [[f64; 3]; 3] {
        self.m
    }

    /// The inverse homography (IR to RGB).
    pub fn inverse(&self) -> Homography {
        Homography {
            m: self.inv,
            inv: self.m,
        }
    }

    /// The IR coordinates of RGB point `(x, y)`; `None` where it maps to infinity.
    pub fn map(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        project(&self.m, x, y)
    }

    /// The RGB coordinates of IR point `(x, y)`; `None` where it maps to infinity.
    pub fn map_inverse(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        project(&self.inv, x, y)
    }

    /// The matrix as text: three lines of three numbers (what [`FromStr`] reads back
    /// exactly).
    ///
    /// [`FromStr`]: std::str::FromStr
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        for row in &self.m {
            out.push_str(&format!("{:?} {:?} {:?}\n", row[0], row[1], row[2]));
        }
        out
    }
}

impl From<Homography> for [[f64; 3]; 3] {
    fn from(h: Homography) -> Self {
        h.m
    }
}

impl TryFrom<[[f64; 3]; 3]> for Homography {
    type Error = Error;

    fn try_from(m: [[f64; 3]; 3]) -> Result<Self> {
        Homography::new(m)
    }
}

impl fmt::Display for Homography {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_text())
    }
}

impl std::str::FromStr for Homography {
    type Err = Error;

    /// Three lines of three numbers each, separated by whitespace and/or commas; blank
    /// lines and lines starting with `#` are skipped.
    fn from_str(text: &str) -> Result<Self> {
        let mut rows: Vec<[f64; 3]> = Vec::with_capacity(3);
        for (k, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|f| !f.is_empty())
                .collect();
            if fields.len() != 3 {
                return Err(Error::Homography(format!(
                    "line {} holds {} numbers, expected 3 (a 3x3 matrix is three lines of \
                     three numbers)",
                    k + 1,
                    fields.len()
                )));
            }
            let mut row = [0.0; 3];
            for (v, f) in row.iter_mut().zip(&fields) {
                *v = f.parse().map_err(|_| {
                    Error::Homography(format!("line {}: {f:?} is not a number", k + 1))
                })?;
            }
            rows.push(row);
        }
        match rows.as_slice() {
            [a, b, c] => Homography::new([*a, *b, *c]),
            _ => Err(Error::Homography(format!(
                "found {} rows of numbers, expected 3 (a 3x3 matrix is three lines of three \
                 numbers)",
                rows.len()
            ))),
        }
    }
}

/// A pixel type that a warp can write (the accepted types, rounded for integers).
trait Sample: Pixel {
    fn from_f32(v: f32) -> Self;
}

impl Sample for u8 {
    #[inline]
    fn from_f32(v: f32) -> Self {
        // `as` saturates; the samples are convex combinations of u8 values.
        (v + 0.5) as u8
    }
}

impl Sample for u16 {
    #[inline]
    fn from_f32(v: f32) -> Self {
        (v + 0.5) as u16
    }
}

impl Sample for f32 {
    #[inline]
    fn from_f32(v: f32) -> Self {
        v
    }
}

/// The RGB point of IR pixel `(x, y)` clamped into the frame, and whether it lies within
/// half a pixel of the frame's pixel centres.
#[inline]
fn source(inv: &[[f64; 3]; 3], x: usize, y: usize, (sh, sw): (usize, usize)) -> (f32, f32, bool) {
    match project(inv, x as f64, y as f64) {
        Some((u, v)) => {
            let inside =
                (-0.5..=sw as f64 - 0.5).contains(&u) && (-0.5..=sh as f64 - 0.5).contains(&v);
            let cu = u.clamp(0.0, (sw - 1) as f64) as f32;
            let cv = v.clamp(0.0, (sh - 1) as f64) as f32;
            (cu, cv, inside)
        }
        None => (0.0, 0.0, false),
    }
}

/// Bilinear warp of `src` (`sh x sw x 3`) onto `out` (`oh x ow x 3`, row-major).
fn warp_plane<T: Sample>(inv: &[[f64; 3]; 3], src: &ArrayView3<'_, T>, out: &mut [T], ow: usize) {
    let (sh, sw, _) = src.dim();
    let data = src.as_slice();
    let at = |y: usize, x: usize, c: usize| -> f32 {
        match data {
            Some(d) => d[3 * (y * sw + x) + c].to_f32(),
            None => src[(y, x, c)].to_f32(),
        }
    };
    out.par_chunks_mut(3 * ow).enumerate().for_each(|(y, row)| {
        for (x, px) in row.chunks_exact_mut(3).enumerate() {
            let (u, v, _) = source(inv, x, y, (sh, sw));
            let (x0, y0) = (u.floor() as usize, v.floor() as usize);
            let (x1, y1) = ((x0 + 1).min(sw - 1), (y0 + 1).min(sh - 1));
            let (fx, fy) = (u - x0 as f32, v - y0 as f32);
            for (c, p) in px.iter_mut().enumerate() {
                let top = at(y0, x0, c) * (1.0 - fx) + at(y0, x1, c) * fx;
                let bottom = at(y1, x0, c) * (1.0 - fx) + at(y1, x1, c) * fx;
                *p = T::from_f32(top * (1.0 - fy) + bottom * fy);
            }
        }
    });
}

/// Warps the colour frame `rgb` onto an IR grid of `ir_dim = (height, width)` through `h`
/// (RGB to IR): bilinear, rows in parallel, points outside the colour frame at its nearest
/// border pixel (the module docs). The result has `rgb`'s pixel type (integers rounded) and
/// is written into `out`, whose buffer is reused when its type and size already fit (no
/// allocation from frame to frame).
///
/// ```rust
/// use fluxcore::register::{warp_rgb_into, Homography};
/// use fluxcore::ColorView;
/// use ndarray::Array3;
///
/// // A 2x upscaled colour frame: IR pixel (x, y) sees RGB pixel (2x, 2y).
/// let rgb = Array3::from_shape_fn((40, 60, 3), |(y, x, c)| (x + y + c) as u8);
/// let h: Homography = "0.5 0 0\n0 0.5 0\n0 0 1".parse()?;
/// let mut out = None;
/// warp_rgb_into(&h, ColorView::U8(rgb.view()), (20, 30), &mut out)?;
/// let Some(ColorView::U8(w)) = out.as_ref().map(|o| o.view()) else { unreachable!() };
/// assert_eq!(w.dim(), (20, 30, 3));
/// assert_eq!(w[(5, 7, 1)], rgb[(10, 14, 1)]);
/// # Ok::<(), fluxcore::Error>(())
/// ```
///
/// # Errors
/// The colour frame's input errors ([`Error::EmptyFrame`], [`Error::NonFinite`],
/// [`Error::Config`] without 3 channels), [`Error::EmptyFrame`] for an empty `ir_dim`.
pub fn warp_rgb_into(
    h: &Homography,
    rgb: ColorView<'_>,
    ir_dim: (usize, usize),
    out: &mut Option<OwnedColor>,
) -> Result<()> {
    rgb.validate()?;
    let (oh, ow) = ir_dim;
    if oh == 0 || ow == 0 {
        return Err(Error::EmptyFrame {
            height: oh,
            width: ow,
        });
    }
    let fits = match out.as_ref() {
        Some(o) if o.pixel_type() == rgb.pixel_type() => {
            dispatch!(o, a => a.dim() == (oh, ow, 3) && a.is_standard_layout())
        }
        _ => false,
    };
    if !fits {
        *out = Some(dispatch!(map &rgb, _a => Array3::zeros((oh, ow, 3))));
    }
    let inv = h.inv;
    match (out.as_mut(), rgb) {
        (Some(OwnedColor::U8(o)), ColorView::U8(a)) => {
            write_warp(&inv, &a, o, ow);
        }
        (Some(OwnedColor::U16(o)), ColorView::U16(a)) => {
            write_warp(&inv, &a, o, ow);
        }
        (Some(OwnedColor::F32(o)), ColorView::F32(a)) => {
            write_warp(&inv, &a, o, ow);
        }
        _ => return Err(Error::Config("internal: warp buffer type".into())),
    }
    Ok(())
}

fn write_warp<T: Sample>(inv: &[[f64; 3]; 3], a: &ArrayView3<'_, T>, o: &mut Array3<T>, ow: usize) {
    if let Some(slice) = o.as_slice_mut() {
        warp_plane(inv, a, slice, ow);
    }
}

/// Which pixels of an IR grid of `ir_dim = (height, width)` see the colour frame of
/// `rgb_dim` through `h` (RGB to IR): those whose point lies within half a pixel of the
/// colour frame's pixel centres.
///
/// ```rust
/// use fluxcore::register::{coverage, Homography};
///
/// // The colour frame covers the IR columns 0..=19 only.
/// let h: Homography = "1 0 0\n0 1 0\n0 0 1".parse()?;
/// let seen = coverage(&h, (30, 20), (30, 40));
/// assert!(seen[(10, 19)] && !seen[(10, 20)]);
/// # Ok::<(), fluxcore::Error>(())
/// ```
pub fn coverage(h: &Homography, rgb_dim: (usize, usize), ir_dim: (usize, usize)) -> Array2<bool> {
    let (oh, ow) = ir_dim;
    let mut seen = Array2::from_elem((oh, ow), false);
    if rgb_dim.0 == 0 || rgb_dim.1 == 0 {
        return seen;
    }
    if let Some(s) = seen.as_slice_mut() {
        s.par_chunks_mut(ow.max(1))
            .enumerate()
            .for_each(|(y, row)| {
                for (x, v) in row.iter_mut().enumerate() {
                    *v = source(&h.inv, x, y, rgb_dim).2;
                }
            });
    }
    seen
}

/// A homography estimated from point pairs, with its reprojection error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The homography (RGB to IR), scaled so that its bottom-right entry is 1 where it is
    /// not 0.
    pub homography: Homography,
    /// Root mean square distance, in IR pixels, between each IR point and its RGB point
    /// mapped through the homography.
    pub rms_error: f64,
    /// The largest of those distances.
    pub max_error: f64,
}

/// Hartley's normalisation of a point set: centroid to the origin, mean distance to it
/// `sqrt(2)`; returns the points and the transform.
fn normalise(p: &[[f64; 2]]) -> (Vec<[f64; 2]>, Matrix3<f64>) {
    let n = p.len() as f64;
    let cx = p.iter().map(|q| q[0]).sum::<f64>() / n;
    let cy = p.iter().map(|q| q[1]).sum::<f64>() / n;
    let d = p.iter().map(|q| (q[0] - cx).hypot(q[1] - cy)).sum::<f64>() / n;
    let s = if d > 0.0 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    let t = Matrix3::new(s, 0.0, -s * cx, 0.0, s, -s * cy, 0.0, 0.0, 1.0);
    let q = p
        .iter()
        .map(|q| [s * (q[0] - cx), s * (q[1] - cy)])
        .collect();
    (q, t)
}

/// `sin` of the angle at `a` of the triangle `a, b, c` (0 when two points coincide).
fn collinearity(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    let (u, v) = ([b[0] - a[0], b[1] - a[1]], [c[0] - a[0], c[1] - a[1]]);
    let norms = u[0].hypot(u[1]) * v[0].hypot(v[1]);
    if norms == 0.0 {
        return 0.0;
    }
    (u[0] * v[1] - u[1] * v[0]).abs() / norms
}

/// Below this sine, three points are taken for collinear (about 0.2 arc seconds).
const COLLINEAR: f64 = 1e-6;

/// Checks one (normalised) point set for duplicates and collinear configurations; `name`
/// is "RGB" or "IR".
fn check_points(q: &[[f64; 2]], name: &str) -> Result<()> {
    for i in 0..q.len() {
        for j in i + 1..q.len() {
            if (q[i][0] - q[j][0]).hypot(q[i][1] - q[j][1]) < 1e-9 {
                return Err(Error::DegeneratePoints(format!(
                    "pairs {} and {} have the same {name} point; every point must be distinct",
                    i + 1,
                    j + 1
                )));
            }
        }
    }
    // All points on one line: the scatter matrix has a (near) zero eigenvalue.
    let n = q.len() as f64;
    let (sxx, sxy, syy) = q.iter().fold((0.0, 0.0, 0.0), |(a, b, c), p| {
        (
            a + p[0] * p[0] / n,
            b + p[0] * p[1] / n,
            c + p[1] * p[1] / n,
        )
    });
    let half_tr = 0.5 * (sxx + syy);
    let disc = (0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy).sqrt();
    if half_tr - disc <= COLLINEAR * COLLINEAR * (half_tr + disc) {
        return Err(Error::DegeneratePoints(format!(
            "all {} {name} points lie on one line; a homography needs 4 points with no 3 on \
             a line",
            q.len()
        )));
    }
    // With exactly 4 pairs, 3 on a line leave the homography undetermined.
    if q.len() == 4 {
        for skip in 0..4 {
            let t: Vec<usize> = (0..4).filter(|&k| k != skip).collect();
            if collinearity(q[t[0]], q[t[1]], q[t[2]]) < COLLINEAR {
                return Err(Error::DegeneratePoints(format!(
                    "{name} points of pairs {}, {} and {} lie on one line; with 4 pairs no 3 \
                     may be collinear (add pairs, or move one)",
                    t[0] + 1,
                    t[1] + 1,
                    t[2] + 1
                )));
            }
        }
    }
    Ok(())
}

/// The homography mapping each `rgb_points[i]` to `ir_points[i]` (`[x, y]` pixel
/// coordinates, the module's convention), by the normalised DLT: exact for 4 pairs in
/// general position, least squares (in the algebraic error) for more. Also returns the
/// reprojection error in IR pixels.
///
/// ```rust
/// use fluxcore::register::estimate_homography;
///
/// // The corners of a 640 x 480 colour frame and where the IR camera sees them.
/// let rgb = [[0.0, 0.0], [639.0, 0.0], [639.0, 479.0], [0.0, 479.0]];
/// let ir = [[10.0, 5.0], [329.5, 5.0], [329.5, 244.5], [10.0, 244.5]];
/// let e = estimate_homography(&rgb, &ir)?;
/// let centre = e.homography.map(320.0, 240.0);
/// assert!(centre.is_some_and(|(x, y)| (x - 170.0).abs() < 1e-6 && (y - 125.0).abs() < 1e-6));
/// assert!(e.max_error < 1e-6);
/// assert!(estimate_homography(&rgb[..3], &ir[..3]).is_err());
/// # Ok::<(), fluxcore::Error>(())
/// ```
///
/// # Errors
/// [`Error::DegeneratePoints`] saying why: lists of different lengths, fewer than 4 pairs,
/// a non-finite coordinate, a point given twice, all points (or, with 4 pairs, 3 of them)
/// on one line, or pairs that leave the homography undetermined or singular.
pub fn estimate_homography(rgb_points: &[[f64; 2]], ir_points: &[[f64; 2]]) -> Result<Estimate> {
    let n = rgb_points.len();
    if ir_points.len() != n {
        return Err(Error::DegeneratePoints(format!(
            "got {n} RGB points but {} IR points; give them in pairs",
            ir_points.len()
        )));
    }
    if n < 4 {
        return Err(Error::DegeneratePoints(format!(
            "needs at least 4 point pairs, got {n}"
        )));
    }
    for (i, (a, b)) in rgb_points.iter().zip(ir_points).enumerate() {
        if !a.iter().chain(b).all(|v| v.is_finite()) {
            return Err(Error::DegeneratePoints(format!(
                "pair {} holds a non-finite coordinate",
                i + 1
            )));
        }
    }
    let (src, ta) = normalise(rgb_points);
    let (dst, tb) = normalise(ir_points);
    check_points(&src, "RGB")?;
    check_points(&dst, "IR")?;
    // Two rows per pair; at least 9 rows (zeros added) so that the SVD gives all of V.
    let rows = (2 * n).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (i, (p, q)) in src.iter().zip(&dst).enumerate() {
        let ([x, y], [u, v]) = (*p, *q);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for c in 0..9 {
            a[(2 * i, c)] = r0[c];
            a[(2 * i + 1, c)] = r1[c];
        }
    }
    let svd = a
        .try_svd(false, true, f64::EPSILON, 100_000)
        .ok_or_else(|| Error::DegeneratePoints("the SVD did not converge".into()))?;
    let Some(vt) = svd.v_t else {
        return Err(Error::DegeneratePoints("the SVD gave no vectors".into()));
    };
    let s = &svd.singular_values;
    if s.len() < 9 || vt.nrows() < 9 {
        return Err(Error::DegeneratePoints("internal: short SVD".into()));
    }
    // A second (near) zero singular value: more than one homography fits.
    if s[7] <= 1e-9 * s[0] {
        return Err(Error::DegeneratePoints(
            "the pairs do not determine a homography (too many of the points lie on one \
             line)"
                .into(),
        ));
    }
    let hn = Matrix3::from_fn(|r, c| vt[(8, 3 * r + c)]);
    let Some(tb_inv) = tb.try_inverse() else {
        return Err(Error::DegeneratePoints("internal: normalisation".into()));
    };
    let mut h = tb_inv * hn * ta;
    let scale = if h[(2, 2)].abs() > 1e-12 * h.norm() {
        h[(2, 2)]
    } else {
        h.norm()
    };
    h /= scale;
    let homography = Homography::new(from_na(&h)).map_err(|e| {
        Error::DegeneratePoints(format!(
            "the pairs give a singular matrix ({})",
            e.to_string().trim_start_matches("invalid homography: ")
        ))
    })?;
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for (p, q) in rgb_points.iter().zip(ir_points) {
        let d = match homography.map(p[0], p[1]) {
            Some((x, y)) => (x - q[0]).hypot(y - q[1]),
            None => f64::INFINITY,
        };
        sum += d * d;
        max = max.max(d);
    }
    Ok(Estimate {
        homography,
        rms_error: (sum / n as f64).sqrt(),
        max_error: max,
    })
}

/// Checks that a region of interest of size `roi` fits frames of size `frame` (both
/// `(height, width)`).
///
/// # Errors
/// [`Error::RoiSize`] naming both sizes.
pub(crate) fn check_roi_size(frame: (usize, usize), roi: (usize, usize)) -> Result<()> {
    if roi == frame {
        return Ok(());
    }
    Err(Error::RoiSize {
        expected_height: frame.0,
        expected_width: frame.1,
        got_height: roi.0,
        got_width: roi.1,
    })
}

/// `h` applied to a homogeneous point (for the tests' reference mapping).
#[cfg(test)]
fn apply(h: &Homography, p: [f64; 2]) -> [f64; 2] {
    let v = to_na(&h.m) * nalgebra::Vector3::new(p[0], p[1], 1.0);
    [v[0] / v[2], v[1] / v[2]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array3;

    fn h_of(text: &str) -> Result<Homography> {
        text.parse()
    }

    /// Scale 0.5, a 3 degree rotation and a shift: the RGB camera of the issue's target.
    fn camera() -> Result<Homography> {
        let (c, s) = (3f64.to_radians().cos(), 3f64.to_radians().sin());
        Homography::new([
            [0.5 * c, -0.5 * s, 6.0],
            [0.5 * s, 0.5 * c, -4.0],
            [1e-6, -2e-6, 1.0],
        ])
    }

    #[test]
    fn text_round_trips_and_bad_text_is_an_error(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let h = camera()?;
        assert_eq!(h_of(&h.to_text())?, h);
        let commas = h_of("# RGB -> IR\n0.5, 0, 4\n\n0,0.5,-2\n0 0 1\n")?;
        assert_eq!(commas.matrix()[0], [0.5, 0.0, 4.0]);
        for (bad, says) in [
            ("1 0 0\n0 1 0\n", "found 2 rows"),
            ("1 0 0\n0 1 0\n0 0 1\n1 1 1", "found 4 rows"),
            ("1 0\n0 1 0\n0 0 1", "line 1 holds 2 numbers"),
            ("1 0 0\n0 1 0 5\n0 0 1", "line 2 holds 4 numbers"),
            ("1 0 0\n0 x 0\n0 0 1", "\"x\" is not a number"),
            ("1 0 0\n0 inf 0\n0 0 1", "entry (2, 2) is inf"),
            ("1 0 0\n0 NaN 0\n0 0 1", "entry (2, 2) is NaN"),
            ("1 2 3\n2 4 6\n0 0 1", "singular"),
            ("0 0 0\n0 0 0\n0 0 0", "singular"),
        ] {
            match bad.parse::<Homography>() {
                Err(Error::Homography(m)) => assert!(m.contains(says), "{bad:?}: {m}"),
                other => panic!("{bad:?}: {other:?}"),
            }
        }
        Ok(())
    }

    #[test]
    fn identity_warp_is_exact_and_buffers_are_reused(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let rgb = Array3::from_shape_fn((17, 23, 3), |(y, x, c)| (7 * x + 11 * y + 3 * c) as u8);
        let mut out = None;
        warp_rgb_into(
            &Homography::identity(),
            ColorView::U8(rgb.view()),
            (17, 23),
            &mut out,
        )?;
        let ptr = match &out {
            Some(OwnedColor::U8(a)) => {
                assert_eq!(a, &rgb);
                a.as_ptr()
            }
            other => panic!("{other:?}"),
        };
        warp_rgb_into(&camera()?, ColorView::U8(rgb.view()), (17, 23), &mut out)?;
        assert!(matches!(&out, Some(OwnedColor::U8(a)) if a.as_ptr() == ptr));
        // Another type gets a buffer of its own.
        let f = rgb.mapv(f32::from);
        warp_rgb_into(
            &Homography::identity(),
            ColorView::F32(f.view()),
            (17, 23),
            &mut out,
        )?;
        assert!(matches!(&out, Some(OwnedColor::F32(a)) if *a == f));
        Ok(())
    }

    /// A linear ramp is reproduced exactly by bilinear sampling wherever the point lies in
    /// the frame; outside, the nearest border value.
    #[test]
    fn warp_samples_bilinearly_and_clamps_outside(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (sh, sw) = (120, 160);
        let ramp = |x: f64, y: f64| 2.0 * x + 0.5 * y + 10.0;
        let rgb = Array3::from_shape_fn((sh, sw, 3), |(y, x, _)| ramp(x as f64, y as f64) as f32);
        let h = camera()?;
        let mut out = None;
        warp_rgb_into(&h, ColorView::F32(rgb.view()), (70, 90), &mut out)?;
        let Some(OwnedColor::F32(w)) = &out else {
            panic!("type")
        };
        let seen = coverage(&h, (sh, sw), (70, 90));
        let (mut inside, mut outside) = (0, 0);
        for ((y, x, c), &v) in w.indexed_iter() {
            let [u, s] = apply(&h.inverse(), [x as f64, y as f64]);
            let (cu, cs) = (u.clamp(0.0, (sw - 1) as f64), s.clamp(0.0, (sh - 1) as f64));
            assert!(
                (f64::from(v) - ramp(cu, cs)).abs() < 1e-3,
                "({y}, {x}, {c})"
            );
            if c == 0 {
                let within =
                    (-0.5..=sw as f64 - 0.5).contains(&u) && (-0.5..=sh as f64 - 0.5).contains(&s);
                assert_eq!(seen[(y, x)], within);
                if within {
                    inside += 1;
                } else {
                    outside += 1;
                }
            }
        }
        assert!(inside > 1000 && outside > 100, "{inside} {outside}");
        Ok(())
    }

    #[test]
    fn exact_pairs_give_the_homography() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let h = camera()?;
        for n in [4, 5, 12] {
            let rgb: Vec<[f64; 2]> = (0..n)
                .map(|k| {
                    let t = k as f64;
                    [
                        20.0 + 600.0 * (0.37 * t).fract(),
                        15.0 + 450.0 * (0.61 * t + 0.2).fract(),
                    ]
                })
                .collect();
            let ir: Vec<[f64; 2]> = rgb.iter().map(|&p| apply(&h, p)).collect();
            let e = estimate_homography(&rgb, &ir)?;
            assert!(e.max_error < 1e-7, "{n}: {e:?}");
            for (p, q) in [[0.0, 0.0], [639.0, 479.0], [320.0, 100.0]]
                .iter()
                .map(|p| (p, apply(&h, *p)))
            {
                let got = e.homography.map(p[0], p[1]).ok_or("no image")?;
                assert!((got.0 - q[0]).abs() < 1e-6 && (got.1 - q[1]).abs() < 1e-6);
            }
        }
        Ok(())
    }

    #[test]
    fn degenerate_pairs_say_why() {
        let sq = [[0.0, 0.0], [100.0, 0.0], [100.0, 80.0], [0.0, 80.0]];
        let ir = [[3.0, 1.0], [53.0, 2.0], [52.0, 43.0], [2.0, 41.0]];
        let says =
            |rgb: &[[f64; 2]], ir: &[[f64; 2]], what: &str| match estimate_homography(rgb, ir) {
                Err(Error::DegeneratePoints(m)) => assert!(m.contains(what), "{m}"),
                other => panic!("{what}: {other:?}"),
            };
        says(&sq[..3], &ir[..3], "at least 4 point pairs, got 3");
        says(&sq, &ir[..3], "4 RGB points but 3 IR points");
        let mut dup = sq;
        dup[3] = dup[1];
        says(&dup, &ir, "pairs 2 and 4 have the same RGB point");
        let mut dup_ir = ir;
        dup_ir[2] = dup_ir[0];
        says(&sq, &dup_ir, "pairs 1 and 3 have the same IR point");
        let line = [
            [0.0, 0.0],
            [10.0, 5.0],
            [20.0, 10.0],
            [40.0, 20.0],
            [-6.0, -3.0],
        ];
        says(
            &line,
            &[ir[0], ir[1], ir[2], ir[3], [9.0, 9.0]],
            "all 5 RGB points lie on one line",
        );
        let three = [[0.0, 0.0], [50.0, 0.0], [100.0, 0.0], [0.0, 80.0]];
        says(&three, &ir, "pairs 1, 2 and 3 lie on one line");
        let mut nan = sq;
        nan[2][1] = f64::NAN;
        says(&nan, &ir, "pair 3 holds a non-finite coordinate");
    }
}
