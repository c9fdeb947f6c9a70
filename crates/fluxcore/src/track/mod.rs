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
//!    then ends (disappearance). With [`TrackConfig::stationary`], a track that stopped
//!    instead stays where it stopped, in state [`TrackState::Stationary`], for as long as a
//!    slow background model says that its appearance is still there (`stationary.rs`).
//!
//! Ids are final as soon as they are given. [`ObjectTracker::finish`] applies the trajectory
//! segment filter (too short, too small or too static tracks are dropped, with their events)
//! and returns the trajectories and events.
//!
//! # Files
//!
//! | Paper | File |
//! |---|---|
//! | Parameters | `config.rs` ([`TrackConfig`]) |
//! | Outputs: objects, trajectories, events | `types.rs` |
//! | Alg. 3, online: graph `O_GR`, association by `D_MOD`, groups, events (steps 1–4) | `associate.rs` |
//! | Alg. 4 lines 4–5: cluster segmentation of a merged group | `cluster.rs`, `watershed.rs` |
//! | `D_MOD` and `C_M` | `distance.rs` |
//! | Correspondence graph, Alg. 4 lines 9–10 | `graph.rs` |
//! | Region features | `region.rs` |
//! | Kalman filter | `kalman.rs` |
//! | Stopped objects (beyond the paper): background model, held masks, stop/start | `stationary.rs` |
//! | Offline, at [`ObjectTracker::finish`]: group births backward pass, segment filter | `revise.rs` |
//!
//! The cluster watershed floods the fused edge map `g_F` of the segmentation (Section IV);
//! inside [`Pipeline`](crate::Pipeline) the tracker reads the map the segmenter computed
//! around each blob instead of computing it again.

pub mod cluster;
pub mod distance;
pub mod graph;
pub mod kalman;
pub mod region;
pub mod watershed;

mod associate;
mod config;
mod history;
mod revise;
mod stationary;
mod types;

use ndarray::{Array2, ArrayView2};

pub(crate) use config::rate_for_frame_rate;
pub use config::TrackConfig;
pub use distance::{multi_stage_distance, DistanceParams, Match, MatchStage};
pub use graph::{CorrespondenceGraph, GraphEdge, GraphEventKind, GraphNode, TrajectorySegment};
pub use history::Retained;
pub use kalman::Kalman;
pub use region::{Region, RegionExtractor, SupportMap};
pub use types::{
    Event, EventKind, Observation, TrackState, TrackedObject, TrackingSummary, Trajectory,
};

use crate::edges::{check_inputs, EdgeIndicators};
use crate::error::{Error, Result};
use crate::frame::{ColorView, FrameView};
use crate::segment::FusedEdges;
use cluster::ClusterScratch;
use history::HistoryScratch;
use types::Track;

/// The online tracker: feed it one label image per frame.
///
/// ```rust
/// use fluxcore::{EdgeConfig, EdgeIndicators, FrameView, ObjectTracker, TrackConfig};
/// use ndarray::Array2;
///
/// let edges = EdgeIndicators::new(EdgeConfig::default())?;
/// let mut tracker = ObjectTracker::new(TrackConfig::default())?;
/// let ir = Array2::<u8>::zeros((48, 64));
/// for t in 0..12 {
///     // One 8x8 object moving right by 2 pixels per frame.
///     let mut labels = Array2::<u32>::zeros((48, 64));
///     let x = 4 + 2 * t;
///     labels.slice_mut(ndarray::s![20..28, x..x + 8]).fill(1);
///     let objects = tracker.update(t as u64, labels.view(), FrameView::U8(ir.view()), None, &edges)?;
///     assert_eq!(objects.len(), 1);
///     assert_eq!(objects[0].id, 1);
/// }
/// let summary = tracker.finish();
/// assert_eq!(summary.trajectories.len(), 1);
/// assert_eq!(summary.trajectories[0].observations.len(), 12);
/// # Ok::<(), fluxcore::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct ObjectTracker {
    cfg: TrackConfig,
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
    keep_history: bool,
    ended: TrackingSummary,
    history: HistoryScratch,
    background: stationary::Background,
    scratch: associate::Scratch,
}

impl ObjectTracker {
    /// A tracker.
    ///
    /// # Errors
    /// [`Error::Config`] when a value is out of range.
    pub fn new(cfg: TrackConfig) -> Result<Self> {
        cfg.validate()?;
        Ok(ObjectTracker {
            cfg,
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
            keep_history: true,
            ended: TrackingSummary::default(),
            history: HistoryScratch::default(),
            background: stationary::Background::default(),
            scratch: associate::Scratch::default(),
        })
    }

    /// The tracker with history kept (`true`, the default: everything until
    /// [`finish`](Self::finish), which revises and filters the whole stream) or bounded
    /// (`false`, for endless streams: memory stays constant however long the stream runs).
    ///
    /// With bounded history every trajectory is revised and filtered as soon as nothing
    /// can change it any more (at the latest [`history_horizon`](Self::history_horizon)
    /// frames after it ended), handed out by [`ended`](Self::ended) after the frame in
    /// which that happened, and forgotten, with its events and graph nodes;
    /// [`finish`](Self::finish) then returns only what is still open. A track open for
    /// very long is handed out in pieces with the same id. Ids and per-frame objects are the
    /// same in both modes; so are the trajectories and events, split between the frames
    /// and `finish`, unless a revision or a piece had to be decided before the tracks
    /// involved ended (see the `history` module of the source).
    ///
    /// ```rust
    /// use fluxcore::{EdgeConfig, EdgeIndicators, FrameView, ObjectTracker, TrackConfig};
    /// use ndarray::Array2;
    ///
    /// let edges = EdgeIndicators::new(EdgeConfig::default())?;
    /// let cfg = TrackConfig { max_coast: 3, ..TrackConfig::default() };
    /// let mut tracker = ObjectTracker::new(cfg)?.with_keep_history(false);
    /// let ir = Array2::<u8>::zeros((48, 64));
    /// let mut ended = Vec::new();
    /// for t in 0..400u64 {
    ///     // An 8x8 object crossing in frames 0..20, then an empty scene.
    ///     let mut labels = Array2::<u32>::zeros((48, 64));
    ///     if t < 20 {
    ///         let x = 4 + 2 * t as usize;
    ///         labels.slice_mut(ndarray::s![20..28, x..x + 8]).fill(1);
    ///     }
    ///     tracker.update(t, labels.view(), FrameView::U8(ir.view()), None, &edges)?;
    ///     ended.extend(tracker.ended().trajectories.iter().cloned());
    /// }
    /// // Handed out while streaming, and forgotten.
    /// assert_eq!(ended.len(), 1);
    /// assert_eq!(ended[0].observations.len(), 20);
    /// assert_eq!(tracker.retained().observations, 0);
    /// assert!(tracker.finish().trajectories.is_empty());
    /// # Ok::<(), fluxcore::Error>(())
    /// ```
    pub fn with_keep_history(mut self, keep: bool) -> Self {
        self.keep_history = keep;
        self
    }

    /// Whether the whole history is kept until [`finish`](Self::finish) (see
    /// [`with_keep_history`](Self::with_keep_history)).
    pub fn keeps_history(&self) -> bool {
        self.keep_history
    }

    /// With bounded history, what became final after the last frame: the trajectories (or
    /// pieces of long open ones) and events handed out, and the ids the segment filter
    /// dropped; always empty when the history is kept.
    pub fn ended(&self) -> &TrackingSummary {
        &self.ended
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

    /// What the tracks expect of the next frame, for the contours' warm start: each live
    /// track with its pixels and the shift `(dy, dx)` that moves them to where its Kalman
    /// filter expects it, and whether that prediction is sure (seen moving in the last frame,
    /// for at least `min_age` frames). An unsure one gives its last mask seen alone instead.
    pub(crate) fn predictions(
        &self,
        min_age: usize,
    ) -> impl Iterator<Item = (&SupportMap, (i64, i64), bool)> + '_ {
        self.tracks
            .iter()
            .filter(|t| !t.absorbed)
            .filter_map(move |t| {
                let sure = t.missed == 0
                    && t.still.state == TrackState::Moving
                    && t.observations.len() >= min_age;
                let mask = if t.missed == 0 && t.support.area > 0 {
                    &t.support
                } else {
                    &t.template
                };
                let (cx, cy) = mask.centroid()?;
                let (x, y) = t.kalman.position();
                let (vx, vy) = t.kalman.velocity();
                let shift = ((y + vy - cy).round() as i64, (x + vx - cx).round() as i64);
                Some((mask, shift, sure))
            })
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
        self.ended = TrackingSummary::default();
        self.background = stationary::Background::default();
    }

    /// Tracks frame `frame` (indices must increase by one from the first): `labels` is its
    /// `FGR` (any distinct non-zero labels), `ir` and `rgb` the frames it was segmented
    /// from, `edges` the edge stage whose fused map `g_F` the cluster watershed floods (use
    /// the segmentation's, [`Segmenter::edge_indicators`](crate::Segmenter::edge_indicators)).
    /// Returns the objects seen in it.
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
        edges: &EdgeIndicators,
    ) -> Result<&[TrackedObject]> {
        check_inputs(ir, rgb)?;
        self.update_unchecked(frame, labels, FusedEdges::compute(edges, ir, rgb))
    }

    /// [`ObjectTracker::update`] for inputs already checked with [`check_inputs`], with the
    /// frame's fused edge map as the segmentation computed it.
    pub(crate) fn update_unchecked(
        &mut self,
        frame: u64,
        labels: ArrayView2<'_, u32>,
        edges: FusedEdges<'_, '_, '_>,
    ) -> Result<&[TrackedObject]> {
        let (ir, rgb) = (edges.ir(), edges.rgb());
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
        self.join_fragments(labels, ir, rgb);
        let nodes = self.link_graph(frame);
        let assigned = self.associate();
        // Before `measure`, which removes ended tracks and so moves track indices.
        for (j, tracks) in assigned.iter().enumerate() {
            let ids: Vec<u64> = tracks.iter().map(|&k| self.tracks[k].id).collect();
            self.graph.node_mut(nodes[j]).tracks = ids;
        }
        self.measure(frame, &assigned, &edges, w);
        self.prev_nodes = nodes;
        self.release(frame);
        Ok(&self.objects)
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
    ///
    /// With bounded history ([`with_keep_history`](Self::with_keep_history) off) only the
    /// tracks not yet handed out by [`ended`](Self::ended) are here, revised and filtered
    /// the same way.
    pub fn finish(&mut self) -> TrackingSummary {
        let mut all: Vec<Track> = std::mem::take(&mut self.finished);
        all.append(&mut self.tracks);
        for t in &mut all {
            // The frames bounded history kept apart (none when the history is kept).
            history::merge_head(t);
        }
        all.sort_by_key(|t| t.id);
        self.revise_group_births(&mut all);
        let summary = self.segment_filter(all);
        self.reset();
        summary
    }
}
