//! The online part of the tracker, run on every frame (Alg. 3; the module docs' steps 1–4):
//! the correspondence graph, the association of tracks to regions, the cut of merged
//! groups, the observations and events, the end of lost tracks.

use std::collections::VecDeque;

use ndarray::ArrayView2;

use super::cluster::{split_cluster_on, Projection};
use super::distance::{multi_stage_distance, Match, MatchStage};
use super::graph::GraphNode;
use super::kalman::Kalman;
use super::region::{Region, SupportMap};
use super::stationary::{Flood, Memory};
use super::types::{Event, EventKind, Observation, Track, TrackState, TrackedObject};
use super::ObjectTracker;
use crate::frame::{ColorView, FrameView, Rect};
use crate::segment::FusedEdges;

/// Track-region pairs that `D_MOD` matches, best first.
type Pairs = Vec<(usize, usize, Match)>;

/// How each track was seen this frame, by track index.
#[derive(Debug, Clone, Default)]
struct Seen {
    /// Whether it has pixels this frame.
    seen: Vec<bool>,
    /// The region of the merged group it is a member of (`usize::MAX` when none).
    group_of: Vec<usize>,
}

/// Buffers of the per-frame steps, kept by the tracker so that they are not allocated
/// again every frame.
#[derive(Debug, Clone, Default)]
pub(super) struct Scratch {
    /// `link_graph`: which regions of the previous and this frame have a link, and the
    /// box/centroid matches.
    linked_prev: Vec<bool>,
    linked_cur: Vec<bool>,
    loose: Pairs,
    /// `ranked_pairs`: the pairs with their ranking keys, and without.
    keyed: Vec<(f32, usize, usize, Match)>,
    pairs: Pairs,
    /// `associate`: tracks already given a region.
    track_done: Vec<bool>,
    /// `measure`.
    seen: Seen,
    /// `join_fragments`: the backgrounds around a pair, and the values of one band.
    bg: Vec<Background>,
    values: Vec<f32>,
    /// `hold_stationary`: the ids of the tracks not seen in this frame at their last masks
    /// (zero elsewhere, and everywhere between frames), and the boxes painted.
    pub(super) unseen: Vec<u32>,
    pub(super) unseen_rects: Vec<Rect>,
    /// `hold_stationary`: the flood fill of a held mask.
    pub(super) flood: Flood,
}

impl ObjectTracker {
    /// Adds this frame's regions to the graph and links them to the previous frame's by
    /// `D_MOD` (frame to frame, no motion compensation, as in the paper): every pair whose
    /// support maps overlap, then the closest box/centroid matches one to one among the
    /// regions left without a link.
    pub(super) fn link_graph(&mut self, frame: u64) -> Vec<usize> {
        self.graph.begin_frame();
        let nodes: Vec<usize> = self
            .regions
            .iter()
            .map(|r| {
                self.graph.add_node(GraphNode {
                    frame,
                    centroid: r.centroid,
                    area: r.area,
                    bbox: r.bbox,
                    tracks: Vec::new(),
                    parents: Vec::new(),
                    children: Vec::new(),
                })
            })
            .collect();
        if self.prev_nodes.len() != self.prev_regions.len() {
            return nodes;
        }
        let p = self.cfg.distance_params();
        let s = &mut self.scratch;
        let (linked_prev, linked_cur, loose) =
            (&mut s.linked_prev, &mut s.linked_cur, &mut s.loose);
        linked_prev.clear();
        linked_prev.resize(self.prev_regions.len(), false);
        linked_cur.clear();
        linked_cur.resize(self.regions.len(), false);
        loose.clear();
        for (i, a) in self.prev_regions.iter().enumerate() {
            for (j, b) in self.regions.iter().enumerate() {
                if let Some(m) =
                    multi_stage_distance(&a.support, a.centroid, (0, 0), &b.support, b.centroid, &p)
                {
                    if m.stage == MatchStage::Support {
                        self.graph.link(self.prev_nodes[i], nodes[j], &m);
                        linked_prev[i] = true;
                        linked_cur[j] = true;
                    } else {
                        loose.push((i, j, m));
                    }
                }
            }
        }
        loose.sort_by(|a, b| a.2.distance.total_cmp(&b.2.distance));
        for &(i, j, m) in loose.iter() {
            if !linked_prev[i] && !linked_cur[j] {
                self.graph.link(self.prev_nodes[i], nodes[j], &m);
                linked_prev[i] = true;
                linked_cur[j] = true;
            }
        }
        nodes
    }

    /// Gives every region the tracks that continue in it (see the module docs, step 2);
    /// regions left without one get new tracks. Returns the track indices per region.
    pub(super) fn associate(&mut self) -> Vec<Vec<usize>> {
        let n_regions = self.regions.len();
        for t in &mut self.tracks {
            t.kalman.predict();
            t.prev_region = t.region;
            t.region = usize::MAX;
        }
        let mut s = std::mem::take(&mut self.scratch);
        self.ranked_pairs(&mut s.keyed, &mut s.pairs);
        let (pairs, track_done) = (&s.pairs, &mut s.track_done);
        let mut assigned: Vec<Vec<usize>> = vec![Vec::new(); n_regions];
        track_done.clear();
        track_done.resize(self.tracks.len(), false);
        // One to one, best first.
        for &(k, j, _) in pairs {
            if !track_done[k] && assigned[j].is_empty() {
                assigned[j].push(k);
                track_done[k] = true;
            }
        }
        // Tracks left over whose prediction overlaps a claimed region join it (merge).
        for &(k, j, m) in pairs {
            if !track_done[k] && m.stage == MatchStage::Support {
                assigned[j].push(k);
                track_done[k] = true;
            }
        }
        self.absorb_pieces(&mut assigned);
        self.attach_fragments(pairs, track_done, &mut assigned);
        self.start_tracks(pairs, track_done, &mut assigned);
        self.scratch = s;
        assigned
    }

    /// `D_MOD` between each predicted track and each region, best first, into `pairs`
    /// (`keyed` is scratch); support matches rank by their overlap relative to the larger
    /// map, so a small piece inside a prediction does not take the track from the whole
    /// object.
    fn ranked_pairs(&self, keyed: &mut Vec<(f32, usize, usize, Match)>, pairs: &mut Pairs) {
        let p = self.cfg.distance_params();
        keyed.clear();
        for (k, t) in self.tracks.iter().enumerate() {
            if t.absorbed {
                continue; // joined into another track by `join_fragments`
            }
            let shift = t.shift();
            for (j, r) in self.regions.iter().enumerate() {
                if let Some(m) = multi_stage_distance(
                    &t.template,
                    t.template_centroid,
                    shift,
                    &r.support,
                    r.centroid,
                    &p,
                ) {
                    let key = if m.stage == MatchStage::Support {
                        let larger = t.template.area.max(r.area).max(1);
                        1.0 - m.overlap as f32 / larger as f32
                    } else {
                        m.distance
                    };
                    keyed.push((key, k, j, m));
                }
            }
        }
        keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
        pairs.clear();
        pairs.extend(keyed.iter().map(|&(_, k, j, m)| (k, j, m)));
    }

    /// Tracks younger than `fragment_age` that meet older ones in one region were pieces
    /// of them (an object entering in parts): they are absorbed, not grouped.
    fn absorb_pieces(&mut self, assigned: &mut [Vec<usize>]) {
        for a in assigned.iter_mut().filter(|a| a.len() > 1) {
            let keep = a
                .iter()
                .copied()
                .max_by_key(|&k| {
                    let t = &self.tracks[k];
                    (
                        t.observations.len().min(self.cfg.fragment_age),
                        t.template.area,
                    )
                })
                .unwrap_or(a[0]);
            let keep_area = self.tracks[keep].template.area as f32;
            a.retain(|&k| {
                // Young and clearly smaller: two people entering side by side are not pieces
                // of each other.
                let t = &self.tracks[k];
                let young = t.observations.len() < self.cfg.fragment_age
                    && (self.cfg.absorb_any_size
                        || (t.template.area as f32)
                            < 2.0 * self.cfg.max_fragment_fraction * keep_area);
                if k != keep && young {
                    self.tracks[k].absorbed = true;
                }
                k == keep || !young
            });
        }
    }

    /// Unclaimed small pieces inside or touching a track's prediction join it (fragments).
    fn attach_fragments(&self, pairs: &Pairs, track_done: &[bool], assigned: &mut [Vec<usize>]) {
        let touching = 1.0 + 2.0 / (self.cfg.box_margin + 1) as f32 + 1e-4;
        let mut fragments: Vec<(usize, usize)> = Vec::new();
        for &(k, j, m) in pairs {
            let r = &self.regions[j];
            let t = &self.tracks[k];
            if assigned[j].is_empty()
                && !fragments.iter().any(|f| f.1 == j)
                && m.distance <= touching
                && (r.area as f32) < self.cfg.max_fragment_fraction * t.template.area as f32
                && track_done[k]
                && !t.absorbed
            {
                fragments.push((k, j));
            }
        }
        for (k, j) in fragments {
            assigned[j].push(k);
        }
    }

    /// New tracks for the regions left without one; one whose region was part of an
    /// assigned track's prediction was born by a split of that track's region.
    fn start_tracks(&mut self, pairs: &Pairs, track_done: &[bool], assigned: &mut [Vec<usize>]) {
        for (j, a) in assigned.iter_mut().enumerate() {
            if a.is_empty() {
                let born_from = pairs
                    .iter()
                    .filter(|(k, jj, m)| {
                        *jj == j && m.stage == MatchStage::Support && track_done[*k]
                    })
                    .max_by_key(|(_, _, m)| m.overlap)
                    .map(|(k, _, _)| self.tracks[*k].id);
                let r = &self.regions[j];
                let id = self.next_id;
                self.next_id += 1;
                let c = &self.cfg;
                self.tracks.push(Track {
                    id,
                    kalman: Kalman::new(
                        r.centroid,
                        (0.0, 0.0),
                        c.measurement_sigma,
                        c.initial_velocity_sigma,
                        c.accel_sigma,
                    ),
                    template: r.support.clone(),
                    template_centroid: r.centroid,
                    support: SupportMap::default(),
                    missed: 0,
                    region: usize::MAX,
                    prev_region: usize::MAX,
                    prev_group: false,
                    observations: Vec::new(),
                    masks: VecDeque::new(),
                    born_from,
                    absorbed: false,
                    streamed: Default::default(),
                    still: Memory::default(),
                });
                a.push(self.tracks.len() - 1);
            }
        }
    }

    /// Measures every track in the regions it was given, updates the filters, records
    /// the observations and events, and ends tracks unseen for too long.
    pub(super) fn measure(
        &mut self,
        frame: u64,
        assigned: &[Vec<usize>],
        edges: &FusedEdges<'_, '_, '_>,
        width: usize,
    ) {
        self.id_labels.fill(0);
        self.objects.clear();
        let mut seen = std::mem::take(&mut self.scratch.seen);
        seen.seen.clear();
        seen.seen.resize(self.tracks.len(), false);
        seen.group_of.clear();
        seen.group_of.resize(self.tracks.len(), usize::MAX);
        // Which tracks each region holds, and the regions of each track (a track may hold
        // a region plus fragments).
        let mut track_regions: Vec<Vec<usize>> = vec![Vec::new(); self.tracks.len()];
        for (j, ks) in assigned.iter().enumerate() {
            for &k in ks {
                track_regions[k].push(j);
            }
        }
        if self.id_labels.as_slice_mut().is_none() {
            return; // unreachable: the tracker allocates it in standard layout
        }
        self.cut_groups(assigned, edges, width, &mut seen);
        self.take_regions(&track_regions, width, &mut seen);
        self.observe(frame, &seen, width);
        self.hold_stationary(frame, &seen.group_of, edges, width);
        self.record_events(frame, assigned, &seen.group_of);
        self.end_lost_tracks();
        self.scratch.seen = seen;
    }

    /// Cuts every merged group among its members (Alg. 4), or gives each member the whole
    /// group without cluster analysis.
    fn cut_groups(
        &mut self,
        assigned: &[Vec<usize>],
        edges: &FusedEdges<'_, '_, '_>,
        width: usize,
        seen: &mut Seen,
    ) {
        for (j, ks) in assigned.iter().enumerate() {
            let r = &self.regions[j];
            if ks.len() == 1 {
                continue;
            }
            for &k in ks {
                seen.group_of[k] = j;
                self.tracks[k].region = j;
            }
            if !self.cfg.cluster_analysis {
                for &k in ks {
                    let t = &mut self.tracks[k];
                    t.support.clone_from(&r.support);
                    seen.seen[k] = true;
                }
                continue;
            }
            let projections: Vec<Projection<'_>> = ks
                .iter()
                .map(|&k| Projection {
                    template: &self.tracks[k].template,
                    shift: self.tracks[k].shift(),
                })
                .collect();
            let counts = split_cluster_on(
                r,
                &projections,
                edges,
                self.cfg.min_member_fraction,
                &mut self.cluster,
                &mut self.cut,
            );
            let rect = r.bbox;
            for (m, &k) in ks.iter().enumerate() {
                let t = &mut self.tracks[k];
                if counts[m] == 0 {
                    t.support.fill_from(rect, width, |_| false);
                    t.support.tighten();
                    continue;
                }
                t.support.fill_from_cut(rect, &self.cut, m as u32 + 1);
                seen.seen[k] = true;
            }
        }
    }

    /// Tracks outside groups take their region's pixels (with their fragments').
    fn take_regions(&mut self, track_regions: &[Vec<usize>], width: usize, seen: &mut Seen) {
        for (k, regions) in track_regions.iter().enumerate() {
            if regions.is_empty() || seen.group_of[k] != usize::MAX {
                continue;
            }
            let t = &mut self.tracks[k];
            t.region = regions[0];
            seen.seen[k] = true;
            if let [j] = regions[..] {
                t.support.clone_from(&self.regions[j].support);
            } else {
                // The union of a region and its fragments.
                let rect = regions[1..]
                    .iter()
                    .fold(self.regions[regions[0]].bbox, |r, &j| {
                        r.union(&self.regions[j].bbox)
                    });
                let regs = &self.regions;
                t.support.fill_from(rect, width, |i| {
                    let (y, x) = ((i / width) as i64, (i % width) as i64);
                    regions.iter().any(|&j| regs[j].support.contains(y, x))
                });
            }
        }
    }

    /// Filters, templates, observations, stored masks and the id image of the tracks seen.
    fn observe(&mut self, frame: u64, seen: &Seen, width: usize) {
        let Some(ids) = self.id_labels.as_slice_mut() else {
            return; // unreachable: checked by `measure`
        };
        let c = self.cfg;
        let height = ids.len() / width.max(1);
        for (k, t) in self.tracks.iter_mut().enumerate() {
            // Occluded members of a group are not missed: the group shows where they are.
            let in_group = seen.group_of[k] != usize::MAX;
            let centroid = if seen.seen[k] {
                t.support.centroid()
            } else {
                None
            };
            let Some(centroid) = centroid else {
                if !in_group {
                    t.missed += 1;
                }
                continue;
            };
            let first = t.observations.is_empty();
            let hidden_box = (in_group
                && !first
                && (t.support.area as f32) < c.hidden_box_fraction * t.template.area as f32)
                .then(|| t.template.rect.shifted_clipped(t.shift(), height, width))
                .flatten();
            if !first {
                let sigma = if in_group {
                    c.group_measurement_sigma
                } else {
                    c.measurement_sigma
                };
                t.kalman.update(centroid, sigma);
            }
            // The template is the shape seen alone (or at birth, for a track born in a group).
            if !in_group || first {
                t.template.clone_from(&t.support);
                t.template_centroid = centroid;
            }
            t.missed = 0;
            let object = TrackedObject {
                id: t.id,
                bbox: hidden_box.unwrap_or(t.support.rect),
                centroid,
                area: t.support.area,
                in_group,
                state: TrackState::Moving,
            };
            t.observations.push(Observation { frame, object });
            if !in_group && c.revise_window > 0 {
                let old = t
                    .masks
                    .front()
                    .is_some_and(|(f, _)| f + c.revise_window as u64 <= frame);
                let mut slot = if old {
                    t.masks.pop_front().map(|m| m.1).unwrap_or_default()
                } else {
                    SupportMap::default()
                };
                slot.clone_from(&t.support);
                t.masks.push_back((frame, slot));
            }
            self.objects.push(object);
            let r = t.support.rect;
            let rw = r.width();
            for y in r.y0..r.y1 {
                for x in r.x0..r.x1 {
                    if t.support.pixels[(y - r.y0) * rw + (x - r.x0)] {
                        ids[y * width + x] = t.id as u32;
                    }
                }
            }
        }
    }

    /// Appearances, merges, and splits of the previous frame's groups.
    fn record_events(&mut self, frame: u64, assigned: &[Vec<usize>], group_of: &[usize]) {
        for t in &self.tracks {
            if t.observations.len() == 1 && t.observations[0].frame == frame && t.missed == 0 {
                self.events.push(Event {
                    frame,
                    kind: EventKind::Appearance,
                    ids: vec![t.id],
                });
            }
        }
        for ks in assigned.iter().filter(|ks| ks.len() > 1) {
            let same = ks.iter().all(|&k| {
                let t = &self.tracks[k];
                t.prev_group && t.prev_region == self.tracks[ks[0]].prev_region
            });
            if !same {
                let mut ids: Vec<u64> = ks.iter().map(|&k| self.tracks[k].id).collect();
                ids.sort_unstable();
                self.events.push(Event {
                    frame,
                    kind: EventKind::Merge,
                    ids,
                });
            }
        }
        self.record_splits(frame, group_of);
        for (k, t) in self.tracks.iter_mut().enumerate() {
            t.prev_group = group_of[k] != usize::MAX;
        }
    }

    /// Groups of the previous frame whose members are no longer all together.
    fn record_splits(&mut self, frame: u64, group_of: &[usize]) {
        let mut prev_groups: Vec<(usize, Vec<usize>)> = Vec::new();
        for (k, t) in self.tracks.iter().enumerate() {
            if t.prev_group && t.prev_region != usize::MAX {
                match prev_groups.iter_mut().find(|g| g.0 == t.prev_region) {
                    Some(g) => g.1.push(k),
                    None => prev_groups.push((t.prev_region, vec![k])),
                }
            }
        }
        for (_, ks) in prev_groups {
            let together = ks
                .iter()
                .all(|&k| group_of[k] != usize::MAX && group_of[k] == group_of[ks[0]]);
            if !together && ks.len() > 1 {
                let mut ids: Vec<u64> = ks.iter().map(|&k| self.tracks[k].id).collect();
                ids.sort_unstable();
                self.events.push(Event {
                    frame,
                    kind: EventKind::Split,
                    ids,
                });
            }
        }
    }

    /// Tracks unseen for too long, and absorbed ones, end.
    fn end_lost_tracks(&mut self) {
        let max_coast = self.cfg.max_coast;
        let mut k = 0;
        while k < self.tracks.len() {
            if self.tracks[k].missed > max_coast || self.tracks[k].absorbed {
                let t = self.tracks.swap_remove(k);
                if let Some(last) = t.observations.last().filter(|_| !t.absorbed) {
                    self.events.push(Event {
                        frame: last.frame,
                        kind: EventKind::Disappearance,
                        ids: vec![t.id],
                    });
                }
                self.finished.push(t);
            } else {
                k += 1;
            }
        }
    }
}

/// Robust level of the background around a group of regions: the median and the spread
/// (1.4826 MAD, at least 1 grey level) of each channel (IR, then R, G, B when given).
#[derive(Debug, Clone)]
struct Background {
    median: [f32; 4],
    sigma: [f32; 4],
    channels: usize,
}

/// Median and scaled MAD of `v` (reordered); `None` when empty.
fn median_mad(v: &mut [f32]) -> Option<(f32, f32)> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, f32::total_cmp);
    let med = v[mid];
    for x in v.iter_mut() {
        *x = (*x - med).abs();
    }
    v.select_nth_unstable_by(mid, f32::total_cmp);
    Some((med, (1.4826 * v[mid]).max(1.0)))
}

/// The pixel's IR and colour values, as many as `channels`.
fn values(ir: FrameView<'_>, rgb: Option<ColorView<'_>>, y: usize, x: usize) -> [f32; 4] {
    let c = rgb.map_or([0.0; 3], |c| c.value(y, x));
    [ir.value(y, x), c[0], c[1], c[2]]
}

/// How two boxes face each other: the bridge between them (the rows, or columns, both
/// cover, across the gap that separates them), the gap and the extent they share across it.
fn bridge_between(a: &Rect, b: &Rect) -> Option<(Rect, usize, usize)> {
    let ox = a.x1.min(b.x1) as i64 - a.x0.max(b.x0) as i64;
    let oy = a.y1.min(b.y1) as i64 - a.y0.max(b.y0) as i64;
    if oy > 0 && ox <= 0 {
        // Side by side: the gap runs along x.
        bridge_along_x(a, b, ox, oy)
    } else if ox > 0 && oy <= 0 {
        // One above the other: the gap runs along y, the same with rows and columns swapped.
        bridge_along_x(&transposed(a), &transposed(b), oy, ox)
            .map(|(rect, gap, across)| (transposed(&rect), gap, across))
    } else {
        None
    }
}

/// [`bridge_between`] for boxes side by side, that share `oy > 0` rows and overlap by
/// `ox <= 0` columns (minus the gap).
fn bridge_along_x(a: &Rect, b: &Rect, ox: i64, oy: i64) -> Option<(Rect, usize, usize)> {
    let shared = oy as usize;
    if 2 * shared < a.height().min(b.height()) {
        return None;
    }
    let rect = Rect {
        y0: a.y0.max(b.y0),
        y1: a.y1.min(b.y1),
        x0: a.x1.min(b.x1),
        x1: a.x0.max(b.x0),
    };
    Some((rect, (-ox) as usize, a.height().max(b.height())))
}

/// The box with rows and columns swapped.
fn transposed(r: &Rect) -> Rect {
    Rect {
        y0: r.x0,
        x0: r.y0,
        y1: r.x1,
        x1: r.y1,
    }
}

/// Joins the sets of `a` and `b` in the union-find forest `parent`.
fn union_roots(parent: &mut [usize], a: usize, b: usize) {
    let (x, y) = (root(parent, a), root(parent, b));
    if x != y {
        parent[x.max(y)] = x.min(y);
    }
}

/// Whether two boxes overlap or touch (at most one pixel apart).
fn boxes_near(a: &Rect, b: &Rect) -> bool {
    a.x0 <= b.x1 + 1 && b.x0 <= a.x1 + 1 && a.y0 <= b.y1 + 1 && b.y0 <= a.y1 + 1
}

/// The root of `i` in the union-find forest `parent`.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

impl ObjectTracker {
    /// Joins the regions of `FGR` that are pieces of one object into one region, before
    /// they become nodes of `O_GR` (see [`TrackConfig::join_fragments`](super::TrackConfig::join_fragments)).
    ///
    /// Two regions are pieces of one object when they face each other across a gap (their
    /// boxes share most of their rows, or columns) no wider than `join_max_gap` times
    /// their extent across it, and at least `join_bridge_fraction` of the unlabelled pixels
    /// of the bridge between them differ from the background around the pair (by more than
    /// `join_contrast_sigmas` robust deviations in IR or a colour channel): the object's
    /// body is there but did not move visibly (the uniform interior of a vehicle, the
    /// aperture problem of the flux tensor) or has no IR contrast (a torso at the
    /// background's temperature). Regions that continue two distinct established tracks
    /// (by the previous frame's id image) are never joined: that is a split, or two objects.
    pub(super) fn join_fragments(
        &mut self,
        labels: ArrayView2<'_, u32>,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
    ) {
        let n = self.regions.len();
        if !self.cfg.join_fragments || n < 2 {
            return;
        }
        let (h, w) = labels.dim();
        let prev_ids = self.previous_ids(h, w);
        let mut parent: Vec<usize> = (0..n).collect();
        let mut joined = false;
        let (mut bg, mut values) = (
            std::mem::take(&mut self.scratch.bg),
            std::mem::take(&mut self.scratch.values),
        );
        for a in 0..n {
            for b in a + 1..n {
                let (ra, rb) = (&self.regions[a], &self.regions[b]);
                // Two distinct established tracks: a split, or two objects, unless they have
                // moved together (pieces of one object tracked apart from their start).
                let mut absorb = None;
                if let (Some(pa), Some(pb)) = (prev_ids[a], prev_ids[b]) {
                    if pa != pb {
                        if let (Some(ka), Some(kb)) = (self.established(pa), self.established(pb)) {
                            if !self.moving_together(ka, kb) {
                                continue;
                            }
                            absorb = Some(self.younger(ka, kb));
                        }
                    }
                }
                let facing = bridge_between(&ra.bbox, &rb.bbox);
                let close = facing.is_none_or(|(_, gap, _)| gap < self.cfg.join_min_gap);
                if close {
                    // Interlocked or touching pieces: no bridge to test. They are joined only
                    // when they continue two tracks that moved together, close all along,
                    // or when both continue the same established track.
                    let near = boxes_near(&ra.bbox, &rb.bbox);
                    let one_track = match (prev_ids[a], prev_ids[b]) {
                        (Some(pa), Some(pb)) => pa == pb && self.established(pa).is_some(),
                        _ => false,
                    };
                    if let (Some(k), true) = (absorb, near) {
                        self.tracks[k].absorbed = true;
                        union_roots(&mut parent, a, b);
                        joined = true;
                    } else if one_track && near {
                        union_roots(&mut parent, a, b);
                        joined = true;
                    }
                    continue;
                }
                let Some((bridge, gap, across)) = facing else {
                    continue;
                };
                if gap as f32 > self.cfg.join_max_gap * across as f32 {
                    continue;
                }
                let union = ra.bbox.union(&rb.bbox);
                bg.clear();
                bg.extend(
                    sides(&union, across, labels.dim())
                        .iter()
                        .filter_map(|r| background(labels, ir, rgb, r, &mut values)),
                );
                if bg.is_empty() {
                    continue;
                }
                if self.bridged(labels, ir, rgb, &bridge, &bg) {
                    if let Some(k) = absorb {
                        self.tracks[k].absorbed = true;
                    }
                    union_roots(&mut parent, a, b);
                    joined = true;
                }
            }
        }
        (self.scratch.bg, self.scratch.values) = (bg, values);
        if joined {
            self.merge_regions(&mut parent, w);
        }
    }

    /// The id each region held in the previous frame's id image (the most frequent one over
    /// its pixels), if any.
    fn previous_ids(&self, h: usize, w: usize) -> Vec<Option<u32>> {
        let ids = self.id_labels.view();
        let fresh = ids.dim() != (h, w);
        self.regions
            .iter()
            .map(|r| {
                if fresh {
                    return None;
                }
                let mut counts: Vec<(u32, usize)> = Vec::new();
                let rect = r.support.rect;
                for y in rect.y0..rect.y1 {
                    for x in rect.x0..rect.x1 {
                        let id = ids[(y, x)];
                        if id == 0 || !r.support.contains(y as i64, x as i64) {
                            continue;
                        }
                        match counts.iter_mut().find(|c| c.0 == id) {
                            Some(c) => c.1 += 1,
                            None => counts.push((id, 1)),
                        }
                    }
                }
                counts.into_iter().max_by_key(|c| (c.1, c.0)).map(|c| c.0)
            })
            .collect()
    }

    /// The index of the track of id `id` when it has been seen for at least
    /// `fragment_age` frames.
    fn established(&self, id: u32) -> Option<usize> {
        self.tracks.iter().position(|t| {
            t.id == u64::from(id) && t.observations.len() >= self.cfg.fragment_age && !t.absorbed
        })
    }

    /// Whether two tracks move together as pieces of one object: neither has stood (a track
    /// held on its own mask while it stood is an object of its own, and two that stood side
    /// by side share a velocity, at rest and as they walk on), and their Kalman velocities
    /// agree within `join_velocity_tolerance` of the faster one's speed (at least of one
    /// pixel per frame).
    fn moving_together(&self, a: usize, b: usize) -> bool {
        if self.tracks[a].still.stood || self.tracks[b].still.stood {
            return false;
        }
        let (va, vb) = (
            self.tracks[a].kalman.velocity(),
            self.tracks[b].kalman.velocity(),
        );
        let speed = va.0.hypot(va.1).max(vb.0.hypot(vb.1)).max(1.0);
        (va.0 - vb.0).hypot(va.1 - vb.1) <= f64::from(self.cfg.join_velocity_tolerance) * speed
    }

    /// The one of two tracks seen in fewer frames (the smaller one on a tie).
    fn younger(&self, a: usize, b: usize) -> usize {
        let key = |k: usize| {
            let t = &self.tracks[k];
            (t.observations.len(), t.template.area)
        };
        if key(a) < key(b) {
            a
        } else {
            b
        }
    }

    /// Whether enough of the unlabelled pixels of `bridge` differ from the background.
    fn bridged(
        &self,
        labels: ArrayView2<'_, u32>,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        bridge: &Rect,
        bg: &[Background],
    ) -> bool {
        let k = self.cfg.join_contrast_sigmas;
        let (mut free, mut body) = (0usize, 0usize);
        for y in bridge.y0..bridge.y1 {
            for x in bridge.x0..bridge.x1 {
                if labels[(y, x)] != 0 {
                    continue;
                }
                free += 1;
                let v = values(ir, rgb, y, x);
                let differs = |b: &Background| {
                    (0..b.channels).any(|c| (v[c] - b.median[c]).abs() > k * b.sigma[c])
                };
                // All bands but one (an end of the object may lie beyond the box, undetected),
                // and all of them where the frame's edge leaves fewer than four: two are met
                // by ground of another surface (road below pavement) as much as by an object.
                let need = bg.len().saturating_sub(1).max(bg.len().min(3));
                if bg.iter().filter(|b| differs(b)).count() >= need {
                    body += 1;
                }
            }
        }
        free > 0 && body as f32 >= self.cfg.join_bridge_fraction * free as f32
    }

    /// Replaces every set of joined regions by their union (at the place of the first).
    fn merge_regions(&mut self, parent: &mut [usize], width: usize) {
        let n = self.regions.len();
        let roots: Vec<usize> = (0..n).map(|i| root(parent, i)).collect();
        let mut merged: Vec<Region> = Vec::with_capacity(n);
        for i in 0..n {
            if roots[i] != i {
                continue;
            }
            let members: Vec<usize> = (i..n).filter(|&j| roots[j] == i).collect();
            if members.len() == 1 {
                merged.push(std::mem::take(&mut self.regions[i]));
                continue;
            }
            let regs = &self.regions;
            let mut rect = regs[i].bbox;
            let (mut area, mut sx, mut sy, mut sir) = (0usize, 0.0, 0.0, 0.0f64);
            let mut srgb = [0.0f64; 3];
            let mut has_rgb = true;
            for &j in &members {
                let r = &regs[j];
                rect = rect.union(&r.bbox);
                let a = r.area as f64;
                area += r.area;
                sx += r.centroid.0 * a;
                sy += r.centroid.1 * a;
                sir += f64::from(r.mean_ir) * a;
                match r.mean_rgb {
                    Some(c) => (0..3).for_each(|k| srgb[k] += f64::from(c[k]) * a),
                    None => has_rgb = false,
                }
            }
            let total = area.max(1) as f64;
            let mut support = SupportMap::default();
            support.fill_from(rect, width, |p| {
                let (y, x) = ((p / width) as i64, (p % width) as i64);
                members.iter().any(|&j| regs[j].support.contains(y, x))
            });
            merged.push(Region {
                label: regs[i].label,
                area,
                centroid: (sx / total, sy / total),
                bbox: rect,
                mean_ir: (sir / total) as f32,
                mean_rgb: has_rgb.then(|| srgb.map(|v| (v / total) as f32)),
                support,
            });
        }
        self.regions = merged;
    }
}

/// The four bands of background around the box of two regions (above, below, left and
/// right of it), as deep as a quarter of the regions' extent across their gap, at least 3
/// pixels. Each band is taken on its own, so that a band over the road and one over the
/// sidewalk do not blur into one wide distribution.
fn sides(union: &Rect, across: usize, (h, w): (usize, usize)) -> [Rect; 4] {
    let band = (across / 4).max(3);
    let outer = union.expand_clipped(band, h, w);
    [
        Rect {
            y1: union.y0,
            ..outer
        },
        Rect {
            y0: union.y1,
            ..outer
        },
        Rect {
            y0: union.y0,
            y1: union.y1,
            x1: union.x0,
            ..outer
        },
        Rect {
            y0: union.y0,
            y1: union.y1,
            x0: union.x1,
            ..outer
        },
    ]
}

/// The background of the unlabelled pixels of `rect`; `None` with fewer than 3.
fn background(
    labels: ArrayView2<'_, u32>,
    ir: FrameView<'_>,
    rgb: Option<ColorView<'_>>,
    rect: &Rect,
    scratch: &mut Vec<f32>,
) -> Option<Background> {
    let channels = if rgb.is_some() { 4 } else { 1 };
    let mut bg = Background {
        median: [0.0; 4],
        sigma: [1.0; 4],
        channels,
    };
    for c in 0..channels {
        scratch.clear();
        for y in rect.y0..rect.y1 {
            for x in rect.x0..rect.x1 {
                if labels[(y, x)] == 0 {
                    scratch.push(values(ir, rgb, y, x)[c]);
                }
            }
        }
        if scratch.len() < 3 {
            return None;
        }
        let (m, s) = median_mad(scratch)?;
        bg.median[c] = m;
        bg.sigma[c] = s;
    }
    Some(bg)
}
