//! Shape-based segmentation refinement (Section V, Algorithm 2): splits a region where
//! people join through narrow necks.
//!
//! The region is eroded with the disk `se1`; with more than one remaining marker, the
//! markers grow by repeated conditional dilation with the disk `se2` inside the region
//! (eq. 28), each pixel going to the marker that reaches it first; pixels reached by two
//! markers in the same round, and pixels of a marker touching (8-neighbourhood) the
//! territory of a marker with a smaller id, are the partition separators. The split is kept only when
//! `ValidateSplit` accepts the parts' sizes (see [`SplitConfig`]).

use ndarray::{ArrayView2, ArrayViewMut2};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::morphology::{check_shape, label_slice, MorphScratch};

/// Parameters of the shape-based split. The defaults suit people of the default scene
/// scale (about 36 x 12 pixels at 320 x 240, the OTCBVS scale): `se1` of radius 3 removes
/// the head, the limbs and necks up to 6 pixels wide where two people join, while the
/// torso (about 10 pixels wide) keeps a marker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SplitConfig {
    /// Whether the split runs at all.
    pub enabled: bool,
    /// se1: radius in pixels of the disk the region is eroded with (>= 1).
    pub se1_radius: usize,
    /// se2: radius in pixels of the disk of each conditional dilation (>= 1).
    pub se2_radius: usize,
    /// ValidateSplit, minimum size: every part has at least this many pixels.
    pub min_part_area: usize,
    /// ValidateSplit, relative size: every part has at least this fraction of the region.
    pub min_part_fraction: f32,
    /// ValidateSplit, maximum size of the cut: the separators hold at most this fraction of
    /// the region.
    pub max_separator_fraction: f32,
    /// ValidateSplit, upright shape model (our addition): any two parts' column ranges
    /// overlap by at most this fraction of the narrower part's width. People are upright
    /// ellipses, so people joined in a group stand side by side, while a cut across one
    /// person (at the waist, where the contour carved the hips) stacks the parts vertically.
    /// 1 disables the check.
    pub max_column_overlap: f32,
    /// ValidateSplit, upright parts (our addition): every part is at least this many times
    /// as tall as it is wide. A standing person is 2-4 times as tall as wide, while the
    /// pieces of a car or van cut at a window or between cab and body are about as tall
    /// as wide. 0 disables the check (the paper).
    pub min_part_aspect: f32,
}

impl Default for SplitConfig {
    fn default() -> Self {
        SplitConfig {
            enabled: true,
            se1_radius: 3,
            se2_radius: 2,
            min_part_area: 60,
            min_part_fraction: 0.15,
            max_separator_fraction: 0.25,
            max_column_overlap: 0.5,
            min_part_aspect: 1.5,
        }
    }
}

impl SplitConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        if !(1..=50).contains(&self.se1_radius) {
            return Err(Error::Config(format!(
                "se1_radius must be in 1..=50 pixels, got {}",
                self.se1_radius
            )));
        }
        if !(1..=50).contains(&self.se2_radius) {
            return Err(Error::Config(format!(
                "se2_radius must be in 1..=50 pixels, got {}",
                self.se2_radius
            )));
        }
        if !(self.min_part_fraction.is_finite() && (0.0..=0.5).contains(&self.min_part_fraction)) {
            return Err(Error::Config(format!(
                "min_part_fraction must be in [0, 0.5], got {}",
                self.min_part_fraction
            )));
        }
        if !(self.max_separator_fraction.is_finite()
            && (0.0..=1.0).contains(&self.max_separator_fraction))
        {
            return Err(Error::Config(format!(
                "max_separator_fraction must be in [0, 1], got {}",
                self.max_separator_fraction
            )));
        }
        if !(self.max_column_overlap.is_finite() && (0.0..=1.0).contains(&self.max_column_overlap))
        {
            return Err(Error::Config(format!(
                "max_column_overlap must be in [0, 1], got {}",
                self.max_column_overlap
            )));
        }
        if !(self.min_part_aspect.is_finite() && (0.0..=100.0).contains(&self.min_part_aspect)) {
            return Err(Error::Config(format!(
                "min_part_aspect must be in [0, 100] (0 turns the check off), got {}",
                self.min_part_aspect
            )));
        }
        Ok(())
    }
}

/// Offsets `(dy, dx)` of the disk of integer radius `r`: `dy^2 + dx^2 <= r^2`.
fn disk(r: usize) -> Vec<(isize, isize)> {
    let r = r as isize;
    let mut v = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            if dy * dy + dx * dx <= r * r {
                v.push((dy, dx));
            }
        }
    }
    v
}

/// Reusable buffers of [`shape_split`].
#[derive(Debug, Default, Clone)]
pub struct SplitScratch {
    eroded: Vec<bool>,
    markers: Vec<u32>,
    owner: Vec<i32>,
    claim: Vec<i32>,
    frontier: Vec<u32>,
    next: Vec<u32>,
    touched: Vec<u32>,
    kept: Vec<bool>,
    morph: MorphScratch,
    areas: Vec<usize>,
    cols: Vec<(usize, usize)>,
    rows: Vec<(usize, usize)>,
    /// The two structuring elements and the radii they were built for.
    se1: (usize, Vec<(isize, isize)>),
    se2: (usize, Vec<(isize, isize)>),
    /// Row-major copies for views that are not row-major.
    region_tmp: Vec<bool>,
    labels_tmp: Vec<u32>,
}

/// The disk of radius `r` in `cache`, rebuilt only when the radius changes.
fn cached_disk(cache: &mut (usize, Vec<(isize, isize)>), r: usize) -> &[(isize, isize)] {
    if cache.0 != r || cache.1.is_empty() {
        *cache = (r, disk(r));
    }
    &cache.1
}

/// Splits one 8-connected region (`region`, true inside) by Algorithm 2. Writes 1-based
/// part labels into `labels` (0 outside and on separators) and returns the number of parts:
/// 1 (label 1 on the whole region) when there is a single marker or the split is rejected,
/// 0 for an empty region.
///
/// # Errors
/// [`Error::ArrayShape`] when `labels` differs in shape from `region`.
pub fn shape_split(
    region: ArrayView2<'_, bool>,
    cfg: &SplitConfig,
    s: &mut SplitScratch,
    mut labels: ArrayViewMut2<'_, u32>,
) -> Result<u32> {
    check_shape("the part labels", region.dim(), labels.dim())?;
    let (h, w) = region.dim();
    let mut region_tmp = std::mem::take(&mut s.region_tmp);
    let r = match region.as_slice() {
        Some(r) => r,
        None => {
            region_tmp.clear();
            region_tmp.extend(region.iter().copied());
            &region_tmp[..]
        }
    };
    let n = match labels.as_slice_mut() {
        Some(l) => split_slice(r, w, h, cfg, s, l),
        None => {
            let mut lt = std::mem::take(&mut s.labels_tmp);
            lt.clear();
            lt.resize(w * h, 0);
            let n = split_slice(r, w, h, cfg, s, &mut lt);
            labels.iter_mut().zip(&lt).for_each(|(d, &v)| *d = v);
            s.labels_tmp = lt;
            n
        }
    };
    s.region_tmp = region_tmp;
    Ok(n)
}

/// [`shape_split`] of a row-major `width x height` region into `labels` (as many values).
pub(crate) fn split_slice(
    region: &[bool],
    width: usize,
    height: usize,
    cfg: &SplitConfig,
    s: &mut SplitScratch,
    labels: &mut [u32],
) -> u32 {
    let n = width * height;
    let area = region.iter().filter(|&&v| v).count();
    let whole = |labels: &mut [u32]| {
        for (l, &r) in labels.iter_mut().zip(region) {
            *l = u32::from(r);
        }
        u32::from(area > 0)
    };
    if area == 0 || !cfg.enabled {
        return whole(labels);
    }
    erode(region, width, height, cfg.se1_radius, s);
    s.markers.resize(n, 0);
    let n_markers = label_slice(&s.eroded, width, height, &mut s.markers, &mut s.morph);
    if n_markers <= 1 {
        return whole(labels);
    }
    grow_markers(region, width, height, cfg.se2_radius, s);
    cut_touching_territories(width, height, s);
    // Parts: components of R without the separators.
    s.kept.clear();
    s.kept.extend((0..n).map(|i| region[i] && s.owner[i] >= 0));
    let separators = (0..n).filter(|&i| region[i] && s.owner[i] < 0).count();
    let n_parts = label_slice(&s.kept, width, height, labels, &mut s.morph);
    if validate_split(labels, width, n_parts, area, separators, cfg, s) {
        n_parts
    } else {
        whole(labels)
    }
}

/// `s.eroded` = RE, the region eroded by the disk se1 of radius `r` (outside the grid is
/// background).
fn erode(region: &[bool], width: usize, height: usize, r: usize, s: &mut SplitScratch) {
    s.eroded.clear();
    s.eroded.resize(width * height, false);
    let se1 = cached_disk(&mut s.se1, r);
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            if !region[i] {
                continue;
            }
            s.eroded[i] = se1.iter().all(|&(dy, dx)| {
                let (yy, xx) = (y as isize + dy, x as isize + dx);
                yy >= 0
                    && xx >= 0
                    && (yy as usize) < height
                    && (xx as usize) < width
                    && region[yy as usize * width + xx as usize]
            });
        }
    }
}

/// Grows the markers (`s.markers`) by conditional dilation with the disk se2 of radius `r`
/// inside the region (eq. 28), first come first served, into `s.owner`: the marker id, or
/// -1 on the pixels two markers claimed in the same round (the separators).
fn grow_markers(region: &[bool], width: usize, height: usize, r: usize, s: &mut SplitScratch) {
    let n = width * height;
    s.owner.clear();
    s.owner.resize(n, 0);
    s.claim.clear();
    s.claim.resize(n, 0);
    s.frontier.clear();
    for i in 0..n {
        if s.markers[i] > 0 {
            s.owner[i] = s.markers[i] as i32;
            s.frontier.push(i as u32);
        }
    }
    let se2 = cached_disk(&mut s.se2, r);
    while !s.frontier.is_empty() {
        s.touched.clear();
        for &p in &s.frontier {
            let p = p as usize;
            let m = s.owner[p];
            let (y, x) = ((p / width) as isize, (p % width) as isize);
            for &(dy, dx) in se2 {
                let (yy, xx) = (y + dy, x + dx);
                if yy < 0 || xx < 0 || yy as usize >= height || xx as usize >= width {
                    continue;
                }
                let q = yy as usize * width + xx as usize;
                if !region[q] || s.owner[q] != 0 {
                    continue;
                }
                match s.claim[q] {
                    0 => {
                        s.claim[q] = m;
                        s.touched.push(q as u32);
                    }
                    c if c != m => s.claim[q] = -1,
                    _ => {}
                }
            }
        }
        s.next.clear();
        for &q in &s.touched {
            let q = q as usize;
            s.owner[q] = s.claim[q];
            s.claim[q] = 0;
            if s.owner[q] > 0 {
                s.next.push(q as u32);
            }
        }
        std::mem::swap(&mut s.frontier, &mut s.next);
    }
}

/// Fronts that meet an even number of pixels apart never claim a pixel in the same round,
/// so their territories touch without a separator: cuts there too (a pixel of marker i with
/// an 8-neighbour owned by a marker j < i becomes a separator, -1 in `s.owner`).
fn cut_touching_territories(width: usize, height: usize, s: &mut SplitScratch) {
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let m = s.owner[i];
            if m <= 0 {
                continue;
            }
            let mut cut = false;
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    let (yy, xx) = (y as isize + dy, x as isize + dx);
                    if yy < 0 || xx < 0 || yy as usize >= height || xx as usize >= width {
                        continue;
                    }
                    let o = s.owner[yy as usize * width + xx as usize];
                    cut |= o > 0 && o < m;
                }
            }
            if cut {
                // Marked in `claim` (all zero after the growth) so later pixels still see
                // this pixel's owner.
                s.claim[i] = -1;
            }
        }
    }
    for i in 0..width * height {
        if s.claim[i] < 0 {
            s.owner[i] = -1;
            s.claim[i] = 0;
        }
    }
}

/// ValidateSplit: whether the `n_parts` parts in `labels` (of a region of `area` pixels,
/// `separators` of them cut) meet the sizes and the upright shape model of [`SplitConfig`].
fn validate_split(
    labels: &[u32],
    width: usize,
    n_parts: u32,
    area: usize,
    separators: usize,
    cfg: &SplitConfig,
    s: &mut SplitScratch,
) -> bool {
    s.areas.clear();
    s.areas.resize(n_parts as usize + 1, 0);
    for &l in labels.iter() {
        s.areas[l as usize] += 1;
    }
    // Column and row range of each part.
    s.cols.clear();
    s.cols.resize(n_parts as usize + 1, (usize::MAX, 0));
    s.rows.clear();
    s.rows.resize(n_parts as usize + 1, (usize::MAX, 0));
    for (i, &l) in labels.iter().enumerate() {
        if l > 0 {
            let (y, x) = (i / width, i % width);
            let c = &mut s.cols[l as usize];
            c.0 = c.0.min(x);
            c.1 = c.1.max(x + 1);
            let r = &mut s.rows[l as usize];
            r.0 = r.0.min(y);
            r.1 = r.1.max(y + 1);
        }
    }
    let upright = s.cols[1..].iter().zip(&s.rows[1..]).all(|(c, r)| {
        let (w, h) = (c.1.saturating_sub(c.0), r.1.saturating_sub(r.0));
        h as f32 >= cfg.min_part_aspect * w as f32
    });
    let side_by_side = (1..=n_parts as usize).all(|a| {
        (a + 1..=n_parts as usize).all(|b| {
            let (ca, cb) = (s.cols[a], s.cols[b]);
            let overlap = ca.1.min(cb.1).saturating_sub(ca.0.max(cb.0));
            let narrower = (ca.1 - ca.0).min(cb.1 - cb.0);
            overlap as f32 <= cfg.max_column_overlap * narrower as f32
        })
    });
    let area_f = area as f32;
    n_parts >= 2
        && side_by_side
        && upright
        && s.areas[1..]
            .iter()
            .all(|&a| a >= cfg.min_part_area && a as f32 >= cfg.min_part_fraction * area_f)
        && separators as f32 <= cfg.max_separator_fraction * area_f
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shape(w: usize, h: usize, f: impl Fn(f32, f32) -> bool) -> Vec<bool> {
        (0..w * h)
            .map(|i| f((i % w) as f32, (i / w) as f32))
            .collect()
    }

    fn split_with(
        region: &[bool],
        w: usize,
        h: usize,
        cfg: &SplitConfig,
    ) -> std::result::Result<(u32, Vec<u32>), Box<dyn std::error::Error>> {
        let region = ArrayView2::from_shape((h, w), region)?;
        let mut labels = ndarray::Array2::zeros((h, w));
        let n = shape_split(region, cfg, &mut SplitScratch::default(), labels.view_mut())?;
        Ok((n, labels.into_raw_vec_and_offset().0))
    }

    fn split(
        region: &[bool],
        w: usize,
        h: usize,
    ) -> std::result::Result<(u32, Vec<u32>), Box<dyn std::error::Error>> {
        split_with(region, w, h, &SplitConfig::default())
    }

    /// Algorithm 2 alone, without the upright-parts check.
    fn split_any_shape(
        region: &[bool],
        w: usize,
        h: usize,
    ) -> std::result::Result<(u32, Vec<u32>), Box<dyn std::error::Error>> {
        let cfg = SplitConfig {
            min_part_aspect: 0.0,
            ..SplitConfig::default()
        };
        split_with(region, w, h, &cfg)
    }

    #[test]
    fn two_disks_on_a_bridge_split_whatever_the_gap(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (w, h) = (100, 60);
        for c2 in 60..68 {
            let c2 = c2 as f32;
            let region = shape(w, h, |x, y| {
                (x - 20.0).hypot(y - 30.0) <= 14.0
                    || (x - c2).hypot(y - 30.0) <= 14.0
                    || ((y - 30.0).abs() <= 1.0 && x > 20.0 && x < c2)
            });
            let (n, labels) = split_any_shape(&region, w, h)?;
            assert_eq!(n, 2, "gap to {c2}");
            // Neither disk is upright as a standing person is: kept whole by default.
            assert_eq!(split(&region, w, h)?.0, 1, "gap to {c2}");
            // The two disk centres are in different parts; separators only on the bridge.
            assert_ne!(labels[30 * w + 20], labels[30 * w + c2 as usize]);
            for (i, (&l, &r)) in labels.iter().zip(&region).enumerate() {
                if r && l == 0 {
                    let x = (i % w) as f32;
                    assert!(x > 30.0 && x < c2 - 10.0, "separator at x = {x}");
                }
            }
        }
        Ok(())
    }

    #[test]
    fn compact_shapes_stay_whole() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (w, h) = (60, 80);
        let ellipse = shape(w, h, |x, y| {
            ((x - 30.0) / 12.0).powi(2) + ((y - 40.0) / 30.0).powi(2) <= 1.0
        });
        let (n, labels) = split(&ellipse, w, h)?;
        assert_eq!(n, 1);
        assert!(labels
            .iter()
            .zip(&ellipse)
            .all(|(&l, &r)| l == u32::from(r)));
        // A person-like shape: a head on a narrow neck does not make a second part.
        let person = shape(w, h, |x, y| {
            ((x - 30.0) / 7.0).powi(2) + ((y - 45.0) / 18.0).powi(2) <= 1.0
                || (x - 30.0).hypot(y - 22.0) <= 4.0
                || ((x - 30.0).abs() <= 1.0 && (22.0..30.0).contains(&y))
        });
        assert_eq!(split(&person, w, h)?.0, 1);
        assert_eq!(split(&vec![false; w * h], w, h)?.0, 0);
        Ok(())
    }

    #[test]
    fn validation_rejects_a_small_part() -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (w, h) = (80, 50);
        // A big disk and a 9x9 knob on a thin neck: two markers, the knob too small.
        let region = shape(w, h, |x, y| {
            (x - 25.0).hypot(y - 25.0) <= 15.0
                || ((52.0..61.0).contains(&x) && (21.0..30.0).contains(&y))
                || ((y - 25.0).abs() <= 1.0 && (38.0..53.0).contains(&x))
        });
        let (n, _) = split(&region, w, h)?;
        assert_eq!(n, 1);
        let loose = SplitConfig {
            min_part_area: 10,
            min_part_fraction: 0.01,
            min_part_aspect: 0.0,
            ..SplitConfig::default()
        };
        assert_eq!(split_with(&region, w, h, &loose)?.0, 2);
        Ok(())
    }

    #[test]
    fn upright_bodies_are_cut_and_a_vehicle_is_not(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (w, h) = (80, 60);
        let neck = |x: f32, y: f32| (y - 30.0).abs() <= 1.0 && (30.0..36.0).contains(&x);
        // Two 12 x 36 bodies side by side on a narrow neck: two people.
        let pair = shape(w, h, |x, y| {
            (12.0..48.0).contains(&y) && ((18.0..30.0).contains(&x) || (36.0..48.0).contains(&x))
                || neck(x, y)
        });
        assert_eq!(split(&pair, w, h)?.0, 2);
        // A van's cab and body, each 24 x 28, on the same neck: one vehicle.
        let van = shape(w, h, |x, y| {
            (16.0..44.0).contains(&y) && ((6.0..30.0).contains(&x) || (36.0..60.0).contains(&x))
                || neck(x, y)
        });
        assert_eq!(split_any_shape(&van, w, h)?.0, 2);
        assert_eq!(split(&van, w, h)?.0, 1);
        let flat = SplitConfig {
            min_part_aspect: f32::NAN,
            ..SplitConfig::default()
        };
        assert!(matches!(flat.validate(), Err(Error::Config(_))));
        Ok(())
    }

    #[test]
    fn labels_of_another_shape_are_an_error() -> std::result::Result<(), Box<dyn std::error::Error>>
    {
        let region = ndarray::Array2::from_elem((5, 4), true);
        let mut labels = ndarray::Array2::zeros((4, 5));
        let e = shape_split(
            region.view(),
            &SplitConfig::default(),
            &mut SplitScratch::default(),
            labels.view_mut(),
        );
        assert!(matches!(e, Err(Error::ArrayShape { .. })), "{e:?}");
        Ok(())
    }
}
