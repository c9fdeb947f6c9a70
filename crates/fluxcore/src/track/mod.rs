//! Persistent multi-object tracking (Section VI, Algorithms 3 and 4).
//!
//! [`ObjectTracker`] takes the regions of `FGR` frame by frame and gives every object an id
//! that it keeps through groups, crossings and occlusions:
//!
//! 1. The features of every region (centroid, area, box, support map, mean IR and colour)
//!    are extracted and the region becomes a node of the correspondence graph `O_GR`,
//!    linked to the regions of the previous frame by the multi-stage overlap distance
//!    `D_MOD` with its confidence `C_M` ([`CorrespondenceGraph`]).
//! 2. Each track has a constant-velocity Kalman filter ([`Kalman`]). Its mask, moved to the
//!    predicted position, is matched to the new regions with `D_MOD`: first one to one (best
//!    matches first), then tracks left over join the region their prediction overlaps (a
//!    merge), small unclaimed pieces inside a track's prediction join that track (a
//!    fragmented object), and other regions start new tracks (appearance).
//! 3. A region holding several tracks is a merged group: it is cut into members by a
//!    marker-controlled watershed whose markers are the members' masks projected to their
//!    predicted positions (Alg. 4, [`cluster`]); each member's pixels update its filter, a
//!    member with no visible share is occluded and coasts on its prediction. When the group
//!    splits, the members' predictions decide which child each one continues as, so labels
//!    pass from parents through the group to the children (Alg. 4 lines 9–10) for any
//!    numbers of parents and children.
//! 4. A track that finds no region coasts on its prediction for up to `max_coast` frames,
//!    then ends (disappearance).
//!
//! Ids are final as soon as they are given. [`ObjectTracker::finish`] applies the trajectory
//! segment filter (too short, too small or too static tracks are dropped, with their events)
//! and returns the trajectories and events.

pub mod cluster;
pub mod distance;
pub mod graph;
pub mod kalman;
pub mod region;
pub mod watershed;

use std::collections::{HashMap, VecDeque};

use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};

pub use distance::{multi_stage_distance, DistanceParams, Match, MatchStage};
pub use graph::{CorrespondenceGraph, GraphEdge, GraphEventKind, GraphNode, TrajectorySegment};
pub use kalman::Kalman;
pub use region::{Region, RegionExtractor, SupportMap};

use crate::edges::{check_inputs, EdgeConfig, EdgeIndicators};
use crate::error::{Error, Result};
use crate::frame::{ColorView, FrameView, Rect};
use cluster::{cut_cluster, split_cluster, ClusterScratch, Projection};

/// Parameters of the tracker; the defaults suit people and vehicles at 320x240 and 30 fps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackConfig {
    /// `D_MOD` support stage: least overlap of the support maps, as a fraction of the
    /// smaller one.
    pub min_support_overlap: f32,
    /// `D_MOD` box stage: largest gap between the boxes, pixels.
    pub box_margin: usize,
    /// `D_MOD` centroid stage: largest distance between the prediction and a region's
    /// centroid, pixels.
    pub gate: f32,
    /// Kalman process noise: standard deviation of the acceleration, pixels per frame^2.
    pub accel_sigma: f64,
    /// Standard deviation of a position measured on an object seen on its own, pixels.
    pub measurement_sigma: f64,
    /// Standard deviation of a position measured on a member of a merged group, pixels:
    /// larger, since the member's visible part moves with the occlusion.
    pub group_measurement_sigma: f64,
    /// Standard deviation of a new track's velocity, pixels per frame.
    pub initial_velocity_sigma: f64,
    /// Resolve merged groups by Kalman prediction + watershed (Alg. 4); off, every member
    /// of a group is reported with the group's pixels (an ablation).
    pub cluster_analysis: bool,
    /// A group member whose watershed share is less than this fraction of its own area is
    /// occluded: not reported, its filter coasts.
    pub min_member_fraction: f32,
    /// A region no track claims joins a track instead of starting one when it is smaller
    /// than this fraction of the track's area and mostly inside its prediction (an object
    /// that fell apart into pieces).
    pub max_fragment_fraction: f32,
    /// A track seen in fewer frames that meets an older (or larger) track in one region, and
    /// is less than `2 * max_fragment_fraction` of its size, is taken as a piece of it (an
    /// object that entered in parts) and absorbed instead of grouped.
    pub fragment_age: usize,
    /// Frames a track may go unseen (coasting on its prediction) before it ends.
    pub max_coast: usize,
    /// Frames of masks each track keeps so that `finish` can revise a group that appeared
    /// as one region (see [`ObjectTracker::finish`]); 0 turns the revision off.
    pub revise_window: usize,
    /// `finish` revises a track's frames before a split into it and a new track only when
    /// its area there was at least this many times the larger of the two after the split.
    pub group_area_ratio: f32,
    /// Segment filter: tracks seen in fewer frames are dropped by `finish`.
    pub min_duration: usize,
    /// Segment filter: tracks whose centroid never moves this far (pixels) from where it
    /// started are dropped by `finish` (flicker of static clutter).
    pub min_displacement: f32,
    /// Segment filter: tracks whose mean area is smaller (pixels) are dropped by `finish`.
    pub min_mean_area: f32,
}

impl Default for TrackConfig {
    fn default() -> Self {
        TrackConfig {
            min_support_overlap: 0.1,
            box_margin: 4,
            gate: 25.0,
            accel_sigma: 0.15,
            measurement_sigma: 1.0,
            group_measurement_sigma: 6.0,
            initial_velocity_sigma: 2.0,
            cluster_analysis: true,
            min_member_fraction: 0.15,
            max_fragment_fraction: 0.35,
            fragment_age: 5,
            max_coast: 15,
            revise_window: 300,
            group_area_ratio: 1.4,
            min_duration: 8,
            min_displacement: 3.0,
            min_mean_area: 30.0,
        }
    }
}

impl TrackConfig {
    /// Checks every value's range.
    ///
    /// # Errors
    /// [`Error::Config`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        let unit = [
            ("min_support_overlap", self.min_support_overlap),
            ("min_member_fraction", self.min_member_fraction),
            ("max_fragment_fraction", self.max_fragment_fraction),
        ];
        for (name, v) in unit {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::Config(format!("{name} must be in [0, 1], got {v}")));
            }
        }
        let nonneg = [
            ("gate", f64::from(self.gate)),
            ("accel_sigma", self.accel_sigma),
            ("initial_velocity_sigma", self.initial_velocity_sigma),
            ("min_displacement", f64::from(self.min_displacement)),
            ("min_mean_area", f64::from(self.min_mean_area)),
            ("group_area_ratio", f64::from(self.group_area_ratio)),
        ];
        for (name, v) in nonneg {
            if !v.is_finite() || v < 0.0 {
                return Err(Error::Config(format!(
                    "{name} must be finite and >= 0, got {v}"
                )));
            }
        }
        for (name, v) in [
            ("measurement_sigma", self.measurement_sigma),
            ("group_measurement_sigma", self.group_measurement_sigma),
        ] {
            if !v.is_finite() || v <= 0.0 {
                return Err(Error::Config(format!(
                    "{name} must be finite and > 0, got {v}"
                )));
            }
        }
        if self.revise_window > 100_000 {
            return Err(Error::Config(format!(
                "revise_window must be at most 100000 frames, got {}",
                self.revise_window
            )));
        }
        for (name, v, max) in [
            ("box_margin", self.box_margin, 1000),
            ("max_coast", self.max_coast, 100_000),
            ("min_duration", self.min_duration, 100_000),
            ("fragment_age", self.fragment_age, 100_000),
        ] {
            if v > max {
                return Err(Error::Config(format!(
                    "{name} must be at most {max}, got {v}"
                )));
            }
        }
        Ok(())
    }

    fn distance_params(&self) -> DistanceParams {
        DistanceParams {
            min_support_overlap: self.min_support_overlap,
            box_margin: self.box_margin,
            gate: self.gate,
        }
    }
}

/// An object of one frame, as the tracker reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackedObject {
    /// Persistent id (1-based).
    pub id: u64,
    /// Bounding box of its pixels.
    pub bbox: Rect,
    /// Centroid `(x, y)` of its pixels.
    pub centroid: (f64, f64),
    /// Pixels.
    pub area: usize,
    /// Whether it is a member of a merged group this frame.
    pub in_group: bool,
}

/// One frame of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Frame index.
    pub frame: u64,
    /// The object in that frame.
    pub object: TrackedObject,
}

/// A whole trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The object's id.
    pub id: u64,
    /// Frames in which it was seen, in order (frames it was occluded or missed are absent).
    pub observations: Vec<Observation>,
}

/// Kinds of tracking events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// A new object (its first frame).
    Appearance,
    /// An object lost for good before the end of the stream (its last frame).
    Disappearance,
    /// Objects joined into one region (the first frame of the group).
    Merge,
    /// Objects of a group are apart again (the first frame they are).
    Split,
}

impl EventKind {
    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Appearance => "appearance",
            EventKind::Disappearance => "disappearance",
            EventKind::Merge => "merge",
            EventKind::Split => "split",
        }
    }
}

/// A tracking event.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Event {
    /// Frame index.
    pub frame: u64,
    /// What happened.
    pub kind: EventKind,
    /// The objects involved, ascending.
    pub ids: Vec<u64>,
}

/// What [`ObjectTracker::finish`] returns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrackingSummary {
    /// Trajectories that passed the segment filter, by id.
    pub trajectories: Vec<Trajectory>,
    /// Events of those objects, in frame order.
    pub events: Vec<Event>,
    /// Ids dropped by the segment filter.
    pub pruned: Vec<u64>,
}

#[derive(Debug, Clone)]
struct Track {
    id: u64,
    kalman: Kalman,
    /// Mask when last seen on its own (projected for matching and as watershed marker).
    template: SupportMap,
    template_centroid: (f64, f64),
    /// This frame's pixels (empty when unseen).
    support: SupportMap,
    /// Consecutive frames unseen.
    missed: usize,
    /// Region index this frame (`usize::MAX` when none) and the previous frame's.
    region: usize,
    prev_region: usize,
    prev_group: bool,
    observations: Vec<Observation>,
    /// Masks of the recent frames it was seen alone in (for `finish`'s revision).
    masks: VecDeque<(u64, SupportMap)>,
    /// The track whose region split to give birth to this one.
    born_from: Option<u64>,
    /// Taken into an older track as one of its pieces; ends without an event.
    absorbed: bool,
}

impl Track {
    fn shift(&self) -> (i64, i64) {
        let (px, py) = self.kalman.position();
        (
            (py - self.template_centroid.1).round() as i64,
            (px - self.template_centroid.0).round() as i64,
        )
    }
}

/// The online tracker: feed it one label image per frame.
#[derive(Debug, Clone)]
pub struct ObjectTracker {
    cfg: TrackConfig,
    edges: EdgeIndicators,
    extractor: RegionExtractor,
    regions: Vec<Region>,
    prev_regions: Vec<Region>,
    prev_nodes: Vec<usize>,
    tracks: Vec<Track>,
    finished: Vec<Track>,
    next_id: u64,
    graph: CorrespondenceGraph,
    events: Vec<Event>,
    objects: Vec<TrackedObject>,
    id_labels: Array2<u32>,
    cluster: ClusterScratch,
    cut: Vec<u32>,
    frame: Option<u64>,
}

impl ObjectTracker {
    /// A tracker; `edges` configures the edge map the cluster watershed floods (use the
    /// segmentation's).
    ///
    /// # Errors
    /// [`Error::Config`] when a value is out of range.
    pub fn new(cfg: TrackConfig, edges: EdgeConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(ObjectTracker {
            cfg,
            edges: EdgeIndicators::new(edges)?,
            extractor: RegionExtractor::default(),
            regions: Vec::new(),
            prev_regions: Vec::new(),
            prev_nodes: Vec::new(),
            tracks: Vec::new(),
            finished: Vec::new(),
            next_id: 1,
            graph: CorrespondenceGraph::default(),
            events: Vec::new(),
            objects: Vec::new(),
            id_labels: Array2::zeros((0, 0)),
            cluster: ClusterScratch::default(),
            cut: Vec::new(),
            frame: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &TrackConfig {
        &self.cfg
    }

    /// The correspondence graph so far.
    pub fn graph(&self) -> &CorrespondenceGraph {
        &self.graph
    }

    /// Events so far (before the segment filter).
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The objects of the last frame.
    pub fn objects(&self) -> &[TrackedObject] {
        &self.objects
    }

    /// The last frame's object ids per pixel (0 background; a group's pixels carry the ids
    /// of the members the watershed gave them to).
    pub fn id_labels(&self) -> ArrayView2<'_, u32> {
        self.id_labels.view()
    }

    /// Forgets everything (ids start again at 1).
    pub fn reset(&mut self) {
        self.prev_regions.clear();
        self.prev_nodes.clear();
        self.tracks.clear();
        self.finished.clear();
        self.next_id = 1;
        self.graph.clear();
        self.events.clear();
        self.objects.clear();
        self.frame = None;
    }

    /// Tracks frame `frame` (indices must increase by one from the first): `labels` is its
    /// `FGR` (any distinct non-zero labels), `ir` and `rgb` the frames it was segmented
    /// from. Returns the objects seen in it.
    ///
    /// # Errors
    /// [`Error::SizeMismatch`] when the inputs differ in size, [`Error::Config`] when the
    /// frame index is not the next one, and the input errors of the edge stage.
    pub fn update(
        &mut self,
        frame: u64,
        labels: ArrayView2<'_, u32>,
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
    ) -> Result<&[TrackedObject]> {
        check_inputs(ir, rgb)?;
        let (h, w) = ir.dim();
        if labels.dim() != (h, w) {
            return Err(Error::SizeMismatch {
                what: "the label image",
                expected_height: h,
                expected_width: w,
                got_height: labels.dim().0,
                got_width: labels.dim().1,
            });
        }
        if let Some(last) = self.frame {
            if frame != last + 1 {
                return Err(Error::Config(format!(
                    "frame {frame} given to the tracker after frame {last}; frames must come \
                     in order without gaps (call reset() to start another stream)"
                )));
            }
            if self.id_labels.dim() != (h, w) {
                return Err(Error::ShapeMismatch {
                    expected_height: self.id_labels.dim().0,
                    expected_width: self.id_labels.dim().1,
                    got_height: h,
                    got_width: w,
                });
            }
        } else {
            self.id_labels = Array2::zeros((h, w));
        }
        self.frame = Some(frame);
        std::mem::swap(&mut self.regions, &mut self.prev_regions);
        self.extractor.extract(labels, ir, rgb, &mut self.regions);
        let nodes = self.link_graph(frame);
        let assigned = self.associate();
        // Before `measure`, which removes ended tracks and so moves track indices.
        for (j, tracks) in assigned.iter().enumerate() {
            let ids: Vec<u64> = tracks.iter().map(|&k| self.tracks[k].id).collect();
            self.graph.node_mut(nodes[j]).tracks = ids;
        }
        self.measure(frame, &assigned, ir, rgb, w);
        self.prev_nodes = nodes;
        Ok(&self.objects)
    }

    /// Adds this frame's regions to the graph and links them to the previous frame's by
    /// `D_MOD` (frame to frame, no motion compensation, as in the paper): every pair whose
    /// support maps overlap, then the closest box/centroid matches one to one among the
    /// regions left without a link.
    fn link_graph(&mut self, frame: u64) -> Vec<usize> {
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
        let mut linked_prev = vec![false; self.prev_regions.len()];
        let mut linked_cur = vec![false; self.regions.len()];
        let mut loose = Vec::new();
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
        for (i, j, m) in loose {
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
    fn associate(&mut self) -> Vec<Vec<usize>> {
        let p = self.cfg.distance_params();
        let n_regions = self.regions.len();
        for t in &mut self.tracks {
            t.kalman.predict();
            t.prev_region = t.region;
            t.region = usize::MAX;
        }
        // D_MOD between each predicted track and each region.
        // Best first; support matches by their overlap relative to the larger map, so a
        // small piece inside a prediction does not take the track from the whole object.
        let mut keyed: Vec<(f32, usize, usize, Match)> = Vec::new();
        for (k, t) in self.tracks.iter().enumerate() {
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
        let pairs: Vec<(usize, usize, Match)> =
            keyed.into_iter().map(|(_, k, j, m)| (k, j, m)).collect();
        let mut assigned: Vec<Vec<usize>> = vec![Vec::new(); n_regions];
        let mut track_done = vec![false; self.tracks.len()];
        // One to one, best first.
        for &(k, j, _) in &pairs {
            if !track_done[k] && assigned[j].is_empty() {
                assigned[j].push(k);
                track_done[k] = true;
            }
        }
        // Tracks left over whose prediction overlaps a claimed region join it (merge).
        for &(k, j, m) in &pairs {
            if !track_done[k] && m.stage == MatchStage::Support {
                assigned[j].push(k);
                track_done[k] = true;
            }
        }
        // Tracks younger than `fragment_age` that meet older ones in one region were pieces
        // of them (an object entering in parts): they are absorbed, not grouped.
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
                    && (t.template.area as f32) < 2.0 * self.cfg.max_fragment_fraction * keep_area;
                if k != keep && young {
                    self.tracks[k].absorbed = true;
                }
                k == keep || !young
            });
        }
        // Unclaimed small pieces inside or touching a track's prediction join it
        // (fragments).
        let touching = 1.0 + 2.0 / (self.cfg.box_margin + 1) as f32 + 1e-4;
        let mut fragments: Vec<(usize, usize)> = Vec::new();
        for &(k, j, m) in &pairs {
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
        // New tracks; one whose region was part of an assigned track's prediction was born
        // by a split of that track's region.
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
                });
                a.push(self.tracks.len() - 1);
            }
        }
        assigned
    }

    /// Measures every track in the regions it was given, updates the filters, records
    /// the observations and events, and ends tracks unseen for too long.
    fn measure(
        &mut self,
        frame: u64,
        assigned: &[Vec<usize>],
        ir: FrameView<'_>,
        rgb: Option<ColorView<'_>>,
        width: usize,
    ) {
        self.id_labels.fill(0);
        self.objects.clear();
        let mut seen = vec![false; self.tracks.len()];
        let mut group_of = vec![usize::MAX; self.tracks.len()];
        // Which tracks each region holds, and the regions of each track (a track may hold
        // a region plus fragments).
        let mut track_regions: Vec<Vec<usize>> = vec![Vec::new(); self.tracks.len()];
        for (j, ks) in assigned.iter().enumerate() {
            for &k in ks {
                track_regions[k].push(j);
            }
        }
        let Some(ids) = self.id_labels.as_slice_mut() else {
            return; // unreachable: the tracker allocates it in standard layout
        };
        for (j, ks) in assigned.iter().enumerate() {
            let r = &self.regions[j];
            if ks.len() == 1 {
                continue;
            }
            for &k in ks {
                group_of[k] = j;
                self.tracks[k].region = j;
            }
            if !self.cfg.cluster_analysis {
                for &k in ks {
                    let t = &mut self.tracks[k];
                    t.support.clone_from(&r.support);
                    seen[k] = true;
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
            let counts = split_cluster(
                r,
                &projections,
                &self.edges,
                ir,
                rgb,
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
                let cut = &self.cut;
                let rw = rect.width();
                t.support.fill_from(rect, width, |i| {
                    let (y, x) = (i / width, i % width);
                    cut[(y - rect.y0) * rw + (x - rect.x0)] == m as u32 + 1
                });
                t.support.tighten();
                seen[k] = true;
            }
        }
        for (k, regions) in track_regions.iter().enumerate() {
            if regions.is_empty() || group_of[k] != usize::MAX {
                continue;
            }
            let t = &mut self.tracks[k];
            t.region = regions[0];
            seen[k] = true;
            if let [j] = regions[..] {
                t.support.clone_from(&self.regions[j].support);
            } else {
                // The union of a region and its fragments.
                let mut rect = self.regions[regions[0]].bbox;
                for &j in &regions[1..] {
                    let b = self.regions[j].bbox;
                    rect = Rect {
                        y0: rect.y0.min(b.y0),
                        x0: rect.x0.min(b.x0),
                        y1: rect.y1.max(b.y1),
                        x1: rect.x1.max(b.x1),
                    };
                }
                let regs = &self.regions;
                t.support.fill_from(rect, width, |i| {
                    let (y, x) = ((i / width) as i64, (i % width) as i64);
                    regions.iter().any(|&j| regs[j].support.contains(y, x))
                });
            }
        }
        // Filters, templates, observations, the id image.
        let c = self.cfg;
        for (k, t) in self.tracks.iter_mut().enumerate() {
            // Occluded members of a group are not missed: the group shows where they are.
            let in_group = group_of[k] != usize::MAX;
            let centroid = if seen[k] { t.support.centroid() } else { None };
            let Some(centroid) = centroid else {
                if !in_group {
                    t.missed += 1;
                }
                continue;
            };
            let first = t.observations.is_empty();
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
                bbox: t.support.rect,
                centroid,
                area: t.support.area,
                in_group,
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
        // Events.
        let mut new_ids = Vec::new();
        for t in &self.tracks {
            if t.observations.len() == 1 && t.observations[0].frame == frame && t.missed == 0 {
                new_ids.push(t.id);
            }
        }
        for id in new_ids {
            self.events.push(Event {
                frame,
                kind: EventKind::Appearance,
                ids: vec![id],
            });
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
        // Groups of the previous frame whose members are no longer all together.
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
        for (k, t) in self.tracks.iter_mut().enumerate() {
            t.prev_group = group_of[k] != usize::MAX;
        }
        // Tracks unseen for too long end.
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

    /// Ends the stream and returns the trajectories (sorted by id) and events of the
    /// objects kept. The tracker is reset afterwards.
    ///
    /// Two revisions need the whole graph. First, objects that entered as one region and
    /// later split (people walking side by side): when a track `B` was born by a split of
    /// track `A`'s region, both then live at least `min_duration` frames, and `A`'s region
    /// before the split was at least `group_area_ratio` times the larger of the two, `A`'s
    /// earlier frames are re-read as a group of both: going backwards from the split, the
    /// two Kalman filters run in reverse and a watershed seeded with their masks at the
    /// split cuts `A`'s stored masks (the last `revise_window` frames), giving `B` the
    /// frames from the start of the group. Second, the trajectory segment filter drops
    /// tracks seen in fewer than `min_duration` frames, moving less than
    /// `min_displacement` or smaller than `min_mean_area` on average, with their events.
    /// Ids already reported online keep their meaning; only the pruned ones vanish.
    pub fn finish(&mut self) -> TrackingSummary {
        let c = self.cfg;
        let mut all: Vec<Track> = std::mem::take(&mut self.finished);
        all.append(&mut self.tracks);
        all.sort_by_key(|t| t.id);
        self.revise_group_births(&mut all);
        let mut trajectories = Vec::new();
        let mut pruned = Vec::new();
        for t in all {
            let obs = &t.observations;
            let Some(first) = obs.first() else {
                pruned.push(t.id);
                continue;
            };
            let (x0, y0) = first.object.centroid;
            let displacement = obs
                .iter()
                .map(|o| {
                    let (x, y) = o.object.centroid;
                    ((x - x0).powi(2) + (y - y0).powi(2)).sqrt()
                })
                .fold(0.0f64, f64::max);
            let mean_area =
                obs.iter().map(|o| o.object.area as f64).sum::<f64>() / obs.len() as f64;
            if obs.len() < c.min_duration
                || displacement < f64::from(c.min_displacement)
                || mean_area < f64::from(c.min_mean_area)
            {
                pruned.push(t.id);
                continue;
            }
            let mut observations = t.observations;
            observations.sort_by_key(|o| o.frame);
            trajectories.push(Trajectory {
                id: t.id,
                observations,
            });
        }
        let mut events = Vec::new();
        for mut e in std::mem::take(&mut self.events) {
            e.ids.retain(|id| pruned.binary_search(id).is_err());
            let keep = match e.kind {
                EventKind::Merge | EventKind::Split => e.ids.len() > 1,
                _ => !e.ids.is_empty(),
            };
            if keep {
                events.push(e);
            }
        }
        events.sort_by_key(|e| e.frame);
        self.reset();
        TrackingSummary {
            trajectories,
            events,
            pruned,
        }
    }

    /// The first revision of [`ObjectTracker::finish`]: groups that appeared as one region.
    fn revise_group_births(&mut self, all: &mut [Track]) {
        let c = self.cfg;
        if c.revise_window == 0 {
            return;
        }
        let index: HashMap<u64, usize> = all.iter().enumerate().map(|(i, t)| (t.id, i)).collect();
        let median = |mut v: Vec<f64>| -> f64 {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied().unwrap_or(0.0)
        };
        let probe = c.min_duration.clamp(2, 10);
        for b in 0..all.len() {
            let Some(&a) = all[b].born_from.and_then(|id| index.get(&id)) else {
                continue;
            };
            let Some(s) = all[b].observations.first().map(|o| o.frame) else {
                continue;
            };
            let after_a: Vec<Observation> = all[a]
                .observations
                .iter()
                .filter(|o| o.frame >= s)
                .take(probe)
                .copied()
                .collect();
            let after_b: Vec<Observation> =
                all[b].observations.iter().take(probe).copied().collect();
            let lives = |t: &Track| t.observations.iter().filter(|o| o.frame >= s).count();
            if a == b
                || after_a.len() < 2
                || after_b.len() < 2
                || lives(&all[a]) < c.min_duration
                || lives(&all[b]) < c.min_duration
            {
                continue;
            }
            let before: Vec<f64> = all[a]
                .observations
                .iter()
                .rev()
                .filter(|o| o.frame < s)
                .take(probe)
                .map(|o| o.object.area as f64)
                .collect();
            let larger = median(after_a.iter().map(|o| o.object.area as f64).collect()).max(
                median(after_b.iter().map(|o| o.object.area as f64).collect()),
            );
            if before.is_empty() || median(before) < f64::from(c.group_area_ratio) * larger {
                continue;
            }
            let template = |t: &Track, from: u64| {
                t.masks
                    .iter()
                    .find(|(f, _)| *f >= from)
                    .map(|(_, m)| m.clone())
            };
            let (Some(ta), Some(tb)) = (template(&all[a], s), template(&all[b], s)) else {
                continue;
            };
            let (Some(ca), Some(cb)) = (ta.centroid(), tb.centroid()) else {
                continue;
            };
            // Reverse-time filters: start at the split with the velocity after it, negated.
            let backward = |obs: &[Observation], at: (f64, f64)| {
                let (first, last) = (obs[0], obs[obs.len() - 1]);
                let dt = (last.frame - first.frame).max(1) as f64;
                let v = (
                    (last.object.centroid.0 - first.object.centroid.0) / dt,
                    (last.object.centroid.1 - first.object.centroid.1) / dt,
                );
                Kalman::new(at, (-v.0, -v.1), c.measurement_sigma, 0.5, c.accel_sigma)
            };
            let mut ka = backward(&after_a, after_a[0].object.centroid);
            let mut kb = backward(&after_b, after_b[0].object.centroid);
            let mut expected = s;
            let mut added: Vec<Observation> = Vec::new();
            let mut revised: Vec<(u64, TrackedObject)> = Vec::new();
            let masks: Vec<(u64, SupportMap)> = all[a]
                .masks
                .iter()
                .rev()
                .filter(|(f, _)| *f < s)
                .cloned()
                .collect();
            let in_group: HashMap<u64, bool> = all[a]
                .observations
                .iter()
                .map(|o| (o.frame, o.object.in_group))
                .collect();
            let mut region = Region::default();
            let mut elevation: Vec<u8> = Vec::new();
            for (f, mask) in masks {
                if f + 1 != expected || in_group.get(&f).copied().unwrap_or(true) {
                    break;
                }
                expected = f;
                // Missed frames on the way back are predicted over.
                ka.predict();
                kb.predict();
                let shift = |k: &Kalman, c0: (f64, f64)| {
                    let (x, y) = k.position();
                    ((y - c0.1).round() as i64, (x - c0.0).round() as i64)
                };
                let members = [
                    Projection {
                        template: &ta,
                        shift: shift(&ka, ca),
                    },
                    Projection {
                        template: &tb,
                        shift: shift(&kb, cb),
                    },
                ];
                region.bbox = mask.rect;
                region.area = mask.area;
                region.support = mask;
                elevation.clear();
                elevation.resize(region.bbox.area(), 0);
                let counts = cut_cluster(
                    &region,
                    &members,
                    &elevation,
                    c.min_member_fraction,
                    &mut self.cluster,
                    &mut self.cut,
                );
                if counts.contains(&0) {
                    break;
                }
                let rect = region.bbox;
                let mut parts = [SupportMap::default(), SupportMap::default()];
                for (m, part) in parts.iter_mut().enumerate() {
                    let cut = &self.cut;
                    part.fill_from(rect, rect.x1, |i| {
                        let (y, x) = (i / rect.x1, i % rect.x1);
                        cut[(y - rect.y0) * rect.width() + (x - rect.x0)] == m as u32 + 1
                    });
                    part.tighten();
                }
                let (Some(ma), Some(mb)) = (parts[0].centroid(), parts[1].centroid()) else {
                    break;
                };
                ka.update(ma, c.group_measurement_sigma);
                kb.update(mb, c.group_measurement_sigma);
                let object = |id: u64, p: &SupportMap, centroid: (f64, f64)| TrackedObject {
                    id,
                    bbox: p.rect,
                    centroid,
                    area: p.area,
                    in_group: true,
                };
                revised.push((f, object(all[a].id, &parts[0], ma)));
                added.push(Observation {
                    frame: f,
                    object: object(all[b].id, &parts[1], mb),
                });
            }
            let Some(start) = added.last().map(|o| o.frame) else {
                continue;
            };
            let revised: HashMap<u64, TrackedObject> = revised.into_iter().collect();
            for o in &mut all[a].observations {
                if let Some(r) = revised.get(&o.frame) {
                    o.object = *r;
                }
            }
            let (id_a, id_b) = (all[a].id, all[b].id);
            added.reverse();
            added.append(&mut all[b].observations);
            all[b].observations = added;
            all[b].born_from = None;
            for e in &mut self.events {
                if e.kind == EventKind::Appearance && e.ids == [id_b] {
                    e.frame = start;
                }
            }
            self.events.push(Event {
                frame: s,
                kind: EventKind::Split,
                ids: vec![id_a.min(id_b), id_a.max(id_b)],
            });
        }
    }
}
