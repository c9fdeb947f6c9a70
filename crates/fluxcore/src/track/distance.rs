//! The multi-stage overlap distance `D_MOD` (Section VI, after Bunyak et al. 2005 \[44\]):
//! three distance functions for three ranges of object motion, each with its own range of
//! values so that a closer kind of match always wins.
//!
//! | stage | motion | test | distance |
//! |---|---|---|---|
//! | support | small | the support maps overlap by at least `min_support_overlap` of the smaller one | `1 - overlap` in `[0, 1)` |
//! | box | medium | the bounding boxes are at most `box_margin` pixels apart | `1 + gap / (box_margin + 1)` in `[1, 2)` |
//! | centroid | large | the centroids are at most `gate` pixels apart | `2 + d / gate` in `[2, 3]` |
//!
//! The confidence of a match is `C_M = 1 - D_MOD / 3`, in `[0, 1]`.

use super::region::SupportMap;
use crate::frame::Rect;

/// Which of the three distance functions matched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MatchStage {
    /// The support maps overlap (small motion).
    Support,
    /// The bounding boxes touch or are close (medium motion).
    BoundingBox,
    /// The centroids are within the gate (large motion).
    Centroid,
}

impl MatchStage {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            MatchStage::Support => "support",
            MatchStage::BoundingBox => "bbox",
            MatchStage::Centroid => "centroid",
        }
    }
}

/// A potential correspondence between two objects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    /// `D_MOD`, in `[0, 3]`.
    pub distance: f32,
    /// `C_M = 1 - D_MOD / 3`.
    pub confidence: f32,
    /// The distance function that matched.
    pub stage: MatchStage,
    /// Overlapping pixels of the support maps (0 unless `stage` is `Support`).
    pub overlap: usize,
}

/// Thresholds of the three stages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceParams {
    /// Support stage: overlap as a fraction of the smaller support map.
    pub min_support_overlap: f32,
    /// Box stage: largest gap between the boxes, pixels.
    pub box_margin: usize,
    /// Centroid stage: largest centroid distance, pixels.
    pub gate: f32,
}

/// Pixels between two boxes along the axis where they are farthest apart (0 when they
/// overlap or touch).
fn box_gap(a: &Rect, b: &Rect) -> usize {
    let gx = b.x0.saturating_sub(a.x1).max(a.x0.saturating_sub(b.x1));
    let gy = b.y0.saturating_sub(a.y1).max(a.y0.saturating_sub(b.y1));
    gx.max(gy)
}

fn moved(r: &Rect, dy: i64, dx: i64) -> Rect {
    let m = |v: usize, d: i64| (v as i64 + d).max(0) as usize;
    Rect {
        y0: m(r.y0, dy),
        x0: m(r.x0, dx),
        y1: m(r.y1, dy),
        x1: m(r.x1, dx),
    }
}

/// `D_MOD` between object `a` moved by `(dy, dx)` (a motion-compensated prediction, or
/// `(0, 0)` for the paper's frame-to-frame distance) and object `b`; `None` when no stage
/// matches. Centroids are `(x, y)`.
pub fn multi_stage_distance(
    a: &SupportMap,
    a_centroid: (f64, f64),
    (dy, dx): (i64, i64),
    b: &SupportMap,
    b_centroid: (f64, f64),
    p: &DistanceParams,
) -> Option<Match> {
    let smaller = a.area.min(b.area);
    if smaller == 0 {
        return None;
    }
    let overlap = a.overlap(b, dy, dx);
    let o = overlap as f32 / smaller as f32;
    let (distance, stage) = if overlap > 0 && o >= p.min_support_overlap {
        (1.0 - o.min(1.0), MatchStage::Support)
    } else {
        let gap = box_gap(&moved(&a.rect, dy, dx), &b.rect);
        if gap <= p.box_margin {
            (
                1.0 + gap as f32 / (p.box_margin + 1) as f32,
                MatchStage::BoundingBox,
            )
        } else {
            let ex = a_centroid.0 + dx as f64 - b_centroid.0;
            let ey = a_centroid.1 + dy as f64 - b_centroid.1;
            let d = (ex * ex + ey * ey).sqrt() as f32;
            if d > p.gate {
                return None;
            }
            (
                2.0 + d / p.gate.max(f32::MIN_POSITIVE),
                MatchStage::Centroid,
            )
        }
    };
    let distance = distance.min(3.0);
    Some(Match {
        distance,
        confidence: 1.0 - distance / 3.0,
        stage,
        overlap: if stage == MatchStage::Support {
            overlap
        } else {
            0
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(y0: usize, x0: usize, h: usize, w: usize) -> (SupportMap, (f64, f64)) {
        let rect = Rect {
            y0,
            x0,
            y1: y0 + h,
            x1: x0 + w,
        };
        let s = SupportMap {
            rect,
            pixels: vec![true; h * w],
            area: h * w,
        };
        let c = (
            x0 as f64 + (w - 1) as f64 / 2.0,
            y0 as f64 + (h - 1) as f64 / 2.0,
        );
        (s, c)
    }

    const P: DistanceParams = DistanceParams {
        min_support_overlap: 0.1,
        box_margin: 4,
        gate: 30.0,
    };

    #[test]
    fn the_stage_follows_the_size_of_the_motion(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        let (a, ca) = block(10, 10, 20, 10);
        // Small motion: 2 columns -> 80% overlap.
        let (b, cb) = block(10, 12, 20, 10);
        let m = multi_stage_distance(&a, ca, (0, 0), &b, cb, &P).ok_or("no result")?;
        assert_eq!(m.stage, MatchStage::Support);
        assert!((m.distance - 0.2).abs() < 1e-6 && m.overlap == 160);
        // Medium: a gap of 3 columns.
        let (b, cb) = block(10, 23, 20, 10);
        let m = multi_stage_distance(&a, ca, (0, 0), &b, cb, &P).ok_or("no result")?;
        assert_eq!(m.stage, MatchStage::BoundingBox);
        assert!((m.distance - 1.6).abs() < 1e-6);
        // Large: 25 px away.
        let (b, cb) = block(10, 35, 20, 10);
        let m = multi_stage_distance(&a, ca, (0, 0), &b, cb, &P).ok_or("no result")?;
        assert_eq!(m.stage, MatchStage::Centroid);
        assert!((m.distance - (2.0 + 25.0 / 30.0)).abs() < 1e-5);
        assert!(m.confidence > 0.0 && m.confidence < 1.0 / 3.0);
        // Too far.
        let (b, cb) = block(10, 60, 20, 10);
        assert!(multi_stage_distance(&a, ca, (0, 0), &b, cb, &P).is_none());
        // The same far object, with the motion compensated, is a perfect match.
        let m = multi_stage_distance(&a, ca, (0, 50), &b, cb, &P).ok_or("no result")?;
        assert_eq!(
            (m.stage, m.distance, m.confidence),
            (MatchStage::Support, 0.0, 1.0)
        );
        Ok(())
    }
}
