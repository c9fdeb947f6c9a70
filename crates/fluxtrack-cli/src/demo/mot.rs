//! CLEAR MOT scores (Bernardin and Stiefelhagen, 2008) of tracks against ground-truth boxes,
//! with IoU as the similarity: MOTA, MOTP, ID switches, false positives, misses.
//!
//! Per frame, the pairs matched in the previous frame are kept while their IoU stays at
//! least the threshold; the remaining boxes are then matched greedily, the pair of highest
//! IoU first (ties by ground-truth id, then track id), never below the threshold. A
//! ground-truth object matched to another track than the one it was last matched to is an
//! ID switch.

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};

/// An axis-aligned box of one object in one frame, in pixels (`x1`, `y1` exclusive).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Obs {
    /// Frame index.
    pub frame: usize,
    /// Object or track id.
    pub id: u64,
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

/// Intersection over union of two boxes; 0 when both are empty.
pub fn iou(a: &Obs, b: &Obs) -> f64 {
    let w = a.x1.min(b.x1).saturating_sub(a.x0.max(b.x0));
    let h = a.y1.min(b.y1).saturating_sub(a.y0.max(b.y0));
    let inter = (w * h) as f64;
    let area = |o: &Obs| (o.x1.saturating_sub(o.x0) * o.y1.saturating_sub(o.y0)) as f64;
    let union = area(a) + area(b) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Counts of a tracking result against the ground truth.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotScores {
    /// Ground-truth boxes, all frames.
    pub gt_boxes: usize,
    /// Track boxes, all frames.
    pub track_boxes: usize,
    /// Ground-truth objects (distinct ids).
    pub gt_objects: usize,
    /// Tracks (distinct ids).
    pub tracks: usize,
    /// Matched pairs, all frames.
    pub matches: usize,
    /// Track boxes matched to no ground truth.
    pub fp: usize,
    /// Ground-truth boxes matched to no track (misses).
    pub fn_: usize,
    /// Matches whose track differs from the object's previous match.
    pub id_switches: usize,
    /// Sum of the IoU of the matches.
    pub iou_sum: f64,
}

impl MotScores {
    /// `1 - (FN + FP + IDSW) / GT`; `None` without ground truth.
    pub fn mota(&self) -> Option<f64> {
        (self.gt_boxes > 0)
            .then(|| 1.0 - (self.fn_ + self.fp + self.id_switches) as f64 / self.gt_boxes as f64)
    }

    /// Mean IoU of the matches; `None` without matches.
    pub fn motp(&self) -> Option<f64> {
        (self.matches > 0).then(|| self.iou_sum / self.matches as f64)
    }
}

fn by_frame(obs: &[Obs]) -> BTreeMap<usize, Vec<Obs>> {
    let mut m: BTreeMap<usize, Vec<Obs>> = BTreeMap::new();
    for o in obs {
        m.entry(o.frame).or_default().push(*o);
    }
    m
}

/// Scores `tracks` against `truth`; a match needs an IoU of at least `min_iou`.
pub fn score(truth: &[Obs], tracks: &[Obs], min_iou: f64) -> MotScores {
    let (gt, hyp) = (by_frame(truth), by_frame(tracks));
    let frames: BTreeSet<usize> = gt.keys().chain(hyp.keys()).copied().collect();
    let ids = |v: &[Obs]| v.iter().map(|o| o.id).collect::<HashSet<u64>>().len();
    let mut s = MotScores {
        gt_boxes: truth.len(),
        track_boxes: tracks.len(),
        gt_objects: ids(truth),
        tracks: ids(tracks),
        ..MotScores::default()
    };
    let empty = Vec::new();
    // Ground-truth id -> track id: in the previous frame, and at the last match ever.
    let mut previous: HashMap<u64, u64> = HashMap::new();
    let mut last: HashMap<u64, u64> = HashMap::new();
    for t in frames {
        let g = gt.get(&t).unwrap_or(&empty);
        let h = hyp.get(&t).unwrap_or(&empty);
        let mut pairs: Vec<(usize, usize, f64)> = Vec::new();
        let (mut g_used, mut h_used) = (vec![false; g.len()], vec![false; h.len()]);
        for (i, a) in g.iter().enumerate() {
            let Some(&track) = previous.get(&a.id) else {
                continue;
            };
            if let Some(j) = h.iter().position(|b| b.id == track) {
                let v = iou(a, &h[j]);
                if v >= min_iou && !h_used[j] {
                    pairs.push((i, j, v));
                    (g_used[i], h_used[j]) = (true, true);
                }
            }
        }
        let mut candidates: Vec<(f64, u64, u64, usize, usize)> = Vec::new();
        for (i, a) in g.iter().enumerate().filter(|(i, _)| !g_used[*i]) {
            for (j, b) in h.iter().enumerate().filter(|(j, _)| !h_used[*j]) {
                let v = iou(a, b);
                if v >= min_iou {
                    candidates.push((v, a.id, b.id, i, j));
                }
            }
        }
        candidates.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        for (v, _, _, i, j) in candidates {
            if !g_used[i] && !h_used[j] {
                pairs.push((i, j, v));
                (g_used[i], h_used[j]) = (true, true);
            }
        }
        previous.clear();
        for &(i, j, v) in &pairs {
            let (object, track) = (g[i].id, h[j].id);
            if last.get(&object).is_some_and(|&p| p != track) {
                s.id_switches += 1;
            }
            last.insert(object, track);
            previous.insert(object, track);
            s.iou_sum += v;
        }
        s.matches += pairs.len();
        s.fn_ += g.len() - pairs.len();
        s.fp += h.len() - pairs.len();
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ob(frame: usize, id: u64, x0: usize, w: usize) -> Obs {
        Obs {
            frame,
            id,
            x0,
            y0: 0,
            x1: x0 + w,
            y1: 10,
        }
    }

    #[test]
    fn iou_of_boxes() {
        assert_eq!(iou(&ob(0, 1, 0, 10), &ob(0, 2, 0, 10)), 1.0);
        assert_eq!(iou(&ob(0, 1, 0, 10), &ob(0, 2, 10, 10)), 0.0);
        assert!((iou(&ob(0, 1, 0, 10), &ob(0, 2, 5, 10)) - 1.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn perfect_tracks_score_one() {
        let gt: Vec<Obs> = (0..5).map(|t| ob(t, 1, 2 * t, 10)).collect();
        let tr: Vec<Obs> = gt.iter().map(|o| Obs { id: 7, ..*o }).collect();
        let s = score(&gt, &tr, 0.5);
        assert_eq!((s.matches, s.fp, s.fn_, s.id_switches), (5, 0, 0, 0));
        assert_eq!(s.mota(), Some(1.0));
        assert_eq!(s.motp(), Some(1.0));
        assert_eq!((s.gt_objects, s.tracks), (1, 1));
    }

    #[test]
    fn misses_false_positives_and_switches_count() {
        // Frame 0: matched to track 7; frame 1: track 8 takes over (a switch); frame 2:
        // the track is off by too much (a miss and a false positive); frame 3: no track.
        let gt = vec![
            ob(0, 1, 0, 10),
            ob(1, 1, 0, 10),
            ob(2, 1, 0, 10),
            ob(3, 1, 0, 10),
        ];
        let tr = vec![ob(0, 7, 0, 10), ob(1, 8, 1, 10), ob(2, 8, 6, 10)];
        let s = score(&gt, &tr, 0.5);
        assert_eq!((s.matches, s.fp, s.fn_, s.id_switches), (2, 1, 2, 1));
        assert_eq!(s.mota(), Some(1.0 - 4.0 / 4.0));
        assert_eq!(MotScores::default().mota(), None);
    }

    #[test]
    fn a_continuing_match_is_kept_over_a_better_newcomer() {
        let gt = vec![ob(0, 1, 0, 10), ob(1, 1, 0, 10)];
        let tr = vec![ob(0, 7, 1, 10), ob(1, 7, 2, 10), ob(1, 9, 0, 10)];
        let s = score(&gt, &tr, 0.5);
        assert_eq!((s.matches, s.fp, s.id_switches), (2, 1, 0));
    }
}
