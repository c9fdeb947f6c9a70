//! Cluster segmentation (Alg. 4 lines 4–5, Fig. 4): the members' masks, projected to their
//! Kalman-predicted positions, are the markers of a marker-controlled watershed that cuts
//! the merged region into one sub-node per member.
//!
//! Pixels that two projections claim are left to the flood, so a member hidden behind
//! another loses its marker and is reported as occluded instead of being given pixels that
//! belong to the one in front. The elevation is `1 - g_F` of the frame (Section IV): the cut
//! follows the IR and colour edges between the members, and is the geodesic Voronoi
//! partition where there are none.

use super::region::{Region, SupportMap};
use super::watershed::{watershed, WatershedScratch};
use crate::edges::{EdgeIndicators, EdgeScratch};
use crate::frame::{ColorView, FrameView};
use crate::segment::FusedEdges;

/// Buffers of the cluster segmentation, reused from frame to frame.
#[derive(Debug, Clone, Default)]
pub struct ClusterScratch {
    g: Vec<f32>,
    elevation: Vec<u8>,
    claims: Vec<u8>,
    owner: Vec<u32>,
    edge: EdgeScratch,
    flood: WatershedScratch,
}

/// A member of a cluster: its shape and where the prediction puts it.
#[derive(Debug, Clone, Copy)]
pub struct Projection<'a> {
    /// The member's mask when last seen on its own.
    pub template: &'a SupportMap,
    /// Shift `(dy, dx)` from the template to the predicted position.
    pub shift: (i64, i64),
}

/// Cuts `region` among `members`; `labels` gets `region.bbox.area()` values, row-major over
/// the box: the 1-based member index of each region pixel, 0 elsewhere (and on pixels no
/// member reaches). Members whose share is under `min_fraction` of their template's area
/// are taken out (hidden) and the region is cut among the others. Returns each member's
/// pixel count (0 for hidden members).
#[allow(clippy::too_many_arguments)]
pub fn split_cluster(
    region: &Region,
    members: &[Projection<'_>],
    edges: &EdgeIndicators,
    ir: FrameView<'_>,
    rgb: Option<ColorView<'_>>,
    min_fraction: f32,
    s: &mut ClusterScratch,
    labels: &mut Vec<u32>,
) -> Vec<usize> {
    let edges = FusedEdges::compute(edges, ir, rgb);
    split_cluster_on(region, members, &edges, min_fraction, s, labels)
}

/// [`split_cluster`] on a frame's fused edge map as an earlier stage computed it.
pub(crate) fn split_cluster_on(
    region: &Region,
    members: &[Projection<'_>],
    edges: &FusedEdges<'_, '_, '_>,
    min_fraction: f32,
    s: &mut ClusterScratch,
    labels: &mut Vec<u32>,
) -> Vec<usize> {
    let rect = region.bbox;
    let n = rect.area();
    s.g.resize(n, 1.0);
    edges.fill(rect, &mut s.edge, &mut s.g);
    let mut elevation = std::mem::take(&mut s.elevation);
    elevation.clear();
    elevation.extend(
        s.g.iter()
            .map(|&g| ((1.0 - g.clamp(0.0, 1.0)) * 255.0).round() as u8),
    );
    let counts = cut_cluster(region, members, &elevation, min_fraction, s, labels);
    s.elevation = elevation;
    counts
}

/// [`split_cluster`] with a given elevation (`region.bbox.area()` values over the box; all
/// zero floods the geodesic Voronoi partition of the projected markers).
pub fn cut_cluster(
    region: &Region,
    members: &[Projection<'_>],
    elevation: &[u8],
    min_fraction: f32,
    s: &mut ClusterScratch,
    labels: &mut Vec<u32>,
) -> Vec<usize> {
    let rect = region.bbox;
    let (w, n) = (rect.width(), rect.area());
    let mask = &region.support.pixels;
    s.claims.clear();
    s.claims.resize(n, 0);
    s.owner.clear();
    s.owner.resize(n, 0);
    for (m, p) in members.iter().enumerate() {
        let (dy, dx) = p.shift;
        for (i, _) in mask.iter().enumerate().take(n).filter(|(_, m)| **m) {
            let (y, x) = ((rect.y0 + i / w) as i64, (rect.x0 + i % w) as i64);
            if p.template.contains(y - dy, x - dx) {
                s.claims[i] = s.claims[i].saturating_add(1);
                s.owner[i] = m as u32 + 1;
            }
        }
    }
    let mut active = vec![true; members.len()];
    let mut counts = vec![0usize; members.len()];
    // At most one retry per member: each round hides at least one more.
    for _ in 0..=members.len() {
        labels.clear();
        labels.extend((0..n).map(|i| {
            let o = s.owner[i];
            if s.claims[i] == 1 && o > 0 && active[o as usize - 1] {
                o
            } else {
                0
            }
        }));
        watershed(elevation, mask, w, rect.height(), labels, &mut s.flood);
        counts.iter_mut().for_each(|c| *c = 0);
        for &l in labels.iter() {
            if l > 0 {
                counts[l as usize - 1] += 1;
            }
        }
        let mut hid = false;
        for (m, p) in members.iter().enumerate() {
            let small = (counts[m] as f32) < min_fraction * p.template.area as f32;
            if active[m] && small && active.iter().filter(|a| **a).count() > 1 {
                active[m] = false;
                hid = true;
            }
        }
        if !hid {
            break;
        }
    }
    for (m, c) in counts.iter_mut().enumerate() {
        if !active[m] {
            *c = 0;
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Rect;

    fn block(y0: usize, x0: usize, h: usize, w: usize) -> SupportMap {
        SupportMap {
            rect: Rect {
                y0,
                x0,
                y1: y0 + h,
                x1: x0 + w,
            },
            pixels: vec![true; h * w],
            area: h * w,
        }
    }

    fn region_of(s: SupportMap) -> Region {
        Region {
            area: s.area,
            bbox: s.rect,
            support: s,
            ..Region::default()
        }
    }

    /// Cuts `region` between members `a` and `b` (unmoved) on flat ground.
    fn cut(region: SupportMap, a: &SupportMap, b: &SupportMap) -> (Vec<usize>, Vec<u32>) {
        let region = region_of(region);
        let members = [
            Projection {
                template: a,
                shift: (0, 0),
            },
            Projection {
                template: b,
                shift: (0, 0),
            },
        ];
        let mut labels = Vec::new();
        let elev = vec![0u8; region.bbox.area()];
        let counts = cut_cluster(
            &region,
            &members,
            &elev,
            0.15,
            &mut ClusterScratch::default(),
            &mut labels,
        );
        (counts, labels)
    }

    #[test]
    fn projected_masks_cut_a_merged_region_into_its_members() {
        // Members 10 wide at columns 0..10 and 12..22, the merged region is columns 0..22.
        let (counts, labels) = cut(
            block(0, 0, 12, 22),
            &block(0, 0, 12, 10),
            &block(0, 12, 12, 10),
        );
        assert_eq!(counts.iter().sum::<usize>(), 12 * 22);
        assert_eq!(counts, vec![12 * 11, 12 * 11]);
        assert_eq!(labels[0], 1);
        assert_eq!(labels[21], 2);
    }

    /// The segmenter's per-blob `g_F`, read back on boxes inside the blobs (and computed
    /// elsewhere), is bit for bit what the edge stage computes on those boxes.
    #[test]
    fn the_segmenters_edge_map_is_the_edge_stages(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        use crate::edges::EdgeScratch;
        use crate::segment::{SegmentConfig, Segmenter};
        use ndarray::{s, Array2, Array3};
        let (h, w) = (40, 60);
        let mut state = 11u32;
        let mut next = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 8
        };
        let ir = Array2::from_shape_fn((h, w), |_| (next() % 256) as u8);
        let rgb = Array3::from_shape_fn((h, w, 3), |_| (next() % 256) as u8);
        let mut motion = Array2::from_elem((h, w), false);
        motion.slice_mut(s![5..20, 4..18]).fill(true);
        motion.slice_mut(s![22..38, 30..55]).fill(true);
        let (ir, rgb) = (FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())));
        let mut seg = Segmenter::new(SegmentConfig::default())?;
        seg.segment(ir, rgb, motion.view())?;
        let edges = seg.fused_edges(ir, rgb);
        let rects = [
            Rect {
                y0: 6,
                x0: 5,
                y1: 19,
                x1: 17,
            },
            Rect {
                y0: 23,
                x0: 31,
                y1: 30,
                x1: 54,
            },
            Rect {
                y0: 22,
                x0: 30,
                y1: 38,
                x1: 55,
            },
            Rect {
                y0: 0,
                x0: 0,
                y1: h,
                x1: w,
            },
        ];
        let mut scratch = EdgeScratch::default();
        for rect in rects {
            let (mut got, mut want) = (vec![0.0; rect.area()], vec![0.0; rect.area()]);
            edges.fill(rect, &mut scratch, &mut got);
            seg.edge_indicators()
                .fused_rect(ir, rgb, rect, &mut scratch, &mut want);
            let bits = |v: &[f32]| v.iter().map(|g| g.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "{rect:?}");
        }
        Ok(())
    }

    #[test]
    fn a_member_covered_by_another_is_hidden() {
        // Member b's projection lies entirely inside a's: every pixel it claims is
        // contested, so it gets no marker and is reported hidden.
        let (counts, _) = cut(
            block(0, 0, 12, 12),
            &block(0, 0, 12, 12),
            &block(2, 2, 8, 8),
        );
        assert_eq!(counts, vec![144, 0]);
    }
}
