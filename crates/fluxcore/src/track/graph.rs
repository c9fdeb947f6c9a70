//! The object correspondence graph `O_GR` (Alg. 3 lines 6–8, 11): nodes are the regions of
//! every frame, edges the `D_MOD` matches between consecutive frames with their confidence
//! `C_M`. Trajectory segments are the chains of nodes with one parent and one child; the
//! numbers of parents and children give the events.

use super::distance::{Match, MatchStage};
use crate::frame::Rect;

/// A node: one region of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GraphNode {
    /// Frame index.
    pub frame: u64,
    /// Centroid `(x, y)`.
    pub centroid: (f64, f64),
    /// Pixels.
    pub area: usize,
    /// Bounding box.
    pub bbox: Rect,
    /// Ids of the tracks the region was given to (several for a merged group).
    pub tracks: Vec<u64>,
    /// Parent node indices (frame - 1).
    pub parents: Vec<usize>,
    /// Child node indices (frame + 1).
    pub children: Vec<usize>,
}

/// An edge: a match between a node and a node of the next frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraphEdge {
    /// Node index in the earlier frame.
    pub parent: usize,
    /// Node index in the later frame.
    pub child: usize,
    /// Confidence `C_M` of the match.
    pub confidence: f32,
    /// The distance function that matched.
    pub stage: MatchStage,
}

/// What a node's parent and child counts say.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GraphEventKind {
    /// No parent.
    Appearance,
    /// No child (and not in the last frame).
    Disappearance,
    /// Several parents.
    Merge,
    /// Several children.
    Split,
}

/// A trajectory segment: consecutive nodes joined one to one.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectorySegment {
    /// Segment label (1-based, in order of the first node).
    pub label: u32,
    /// Node indices, in frame order.
    pub nodes: Vec<usize>,
    /// Labels of the segments that lead into the first node.
    pub parents: Vec<u32>,
    /// Labels of the segments that the last node leads into.
    pub children: Vec<u32>,
}

/// The correspondence graph of a stream, built frame by frame.
#[derive(Debug, Clone, Default)]
pub struct CorrespondenceGraph {
    nodes: Vec<GraphNode>,
    edges: Vec<GraphEdge>,
    /// Index of the first node of the newest frame.
    frame_start: usize,
}

impl CorrespondenceGraph {
    /// Nodes, in frame order.
    pub fn nodes(&self) -> &[GraphNode] {
        &self.nodes
    }

    /// Edges, in frame order.
    pub fn edges(&self) -> &[GraphEdge] {
        &self.edges
    }

    /// Starts a new frame; returns the index its first node will get.
    pub(crate) fn begin_frame(&mut self) -> usize {
        self.frame_start = self.nodes.len();
        self.frame_start
    }

    /// Adds a node of the current frame; returns its index.
    pub(crate) fn add_node(&mut self, node: GraphNode) -> usize {
        self.nodes.push(node);
        self.nodes.len() - 1
    }

    /// Links two nodes.
    pub(crate) fn link(&mut self, parent: usize, child: usize, m: &Match) {
        self.edges.push(GraphEdge {
            parent,
            child,
            confidence: m.confidence,
            stage: m.stage,
        });
        self.nodes[parent].children.push(child);
        self.nodes[child].parents.push(parent);
    }

    /// Mutable node (to record the tracks given to it).
    pub(crate) fn node_mut(&mut self, i: usize) -> &mut GraphNode {
        &mut self.nodes[i]
    }

    /// Forgets the nodes of the frames before `frame` and their edges (bounded history);
    /// returns how many nodes went, by which every later node index moved down.
    pub(crate) fn forget_before(&mut self, frame: u64) -> usize {
        let gone = self.nodes.partition_point(|n| n.frame < frame);
        if gone == 0 {
            return 0;
        }
        self.nodes.drain(..gone);
        for n in &mut self.nodes {
            n.parents.retain(|&p| p >= gone);
            for p in &mut n.parents {
                *p -= gone;
            }
            for c in &mut n.children {
                *c -= gone;
            }
        }
        self.edges.retain(|e| e.parent >= gone);
        for e in &mut self.edges {
            e.parent -= gone;
            e.child -= gone;
        }
        self.frame_start = self.frame_start.saturating_sub(gone);
        gone
    }

    /// Removes everything.
    pub fn clear(&mut self) {
        self.nodes.clear();
        self.edges.clear();
        self.frame_start = 0;
    }

    /// Events by the parent and child counts of every node, `(node, kind)`, in node order.
    /// Nodes of the first and the last frame have no appearance/disappearance events.
    pub fn events(&self) -> Vec<(usize, GraphEventKind)> {
        let (first, last) = match (self.nodes.first(), self.nodes.last()) {
            (Some(a), Some(b)) => (a.frame, b.frame),
            _ => return Vec::new(),
        };
        let mut out = Vec::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if n.parents.is_empty() && n.frame != first {
                out.push((i, GraphEventKind::Appearance));
            }
            if n.parents.len() > 1 {
                out.push((i, GraphEventKind::Merge));
            }
            if n.children.len() > 1 {
                out.push((i, GraphEventKind::Split));
            }
            if n.children.is_empty() && n.frame != last {
                out.push((i, GraphEventKind::Disappearance));
            }
        }
        out
    }

    /// The trajectory segments: maximal chains where each link is the only child of its
    /// parent and the only parent of its child, labelled in order of their first node.
    pub fn segments(&self) -> Vec<TrajectorySegment> {
        let n = self.nodes.len();
        let mut seg_of = vec![u32::MAX; n];
        let mut segments: Vec<TrajectorySegment> = Vec::new();
        for start in 0..n {
            if seg_of[start] != u32::MAX {
                continue;
            }
            let label = segments.len() as u32 + 1;
            let mut chain = vec![start];
            seg_of[start] = label;
            let mut cur = start;
            // Follow one-to-one links.
            while let [next] = self.nodes[cur].children[..] {
                if self.nodes[next].parents.len() != 1 || seg_of[next] != u32::MAX {
                    break;
                }
                seg_of[next] = label;
                chain.push(next);
                cur = next;
            }
            segments.push(TrajectorySegment {
                label,
                nodes: chain,
                parents: Vec::new(),
                children: Vec::new(),
            });
        }
        for s in &mut segments {
            let (Some(&head), Some(&tail)) = (s.nodes.first(), s.nodes.last()) else {
                continue;
            };
            s.parents = self.nodes[head]
                .parents
                .iter()
                .map(|&p| seg_of[p])
                .collect();
            s.children = self.nodes[tail]
                .children
                .iter()
                .map(|&c| seg_of[c])
                .collect();
            s.parents.sort_unstable();
            s.parents.dedup();
            s.children.sort_unstable();
            s.children.dedup();
        }
        segments
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(frame: u64) -> GraphNode {
        GraphNode {
            frame,
            centroid: (0.0, 0.0),
            area: 1,
            bbox: Rect::default(),
            tracks: Vec::new(),
            parents: Vec::new(),
            children: Vec::new(),
        }
    }

    #[test]
    fn forgetting_old_frames_keeps_the_later_links() {
        let m = Match {
            distance: 0.1,
            confidence: 0.9,
            stage: MatchStage::Support,
            overlap: 1,
        };
        // Frames 0..6, two nodes a frame, each linked to both of the previous frame.
        let mut g = CorrespondenceGraph::default();
        let mut prev: Vec<usize> = Vec::new();
        for frame in 0..6u64 {
            g.begin_frame();
            let cur: Vec<usize> = (0..2).map(|_| g.add_node(node(frame))).collect();
            for &p in &prev {
                for &c in &cur {
                    g.link(p, c, &m);
                }
            }
            prev = cur;
        }
        assert_eq!(g.forget_before(0), 0);
        assert_eq!(g.forget_before(4), 8);
        assert_eq!(g.nodes().len(), 4);
        assert!(g.nodes().iter().all(|n| n.frame >= 4));
        // Frame 4 lost its parents; frame 5 still has both of frame 4.
        assert!(g.nodes()[0].parents.is_empty());
        assert_eq!(g.nodes()[2].parents, vec![0, 1]);
        assert_eq!(g.nodes()[0].children, vec![2, 3]);
        assert_eq!(g.edges().len(), 4);
        assert!(g
            .edges()
            .iter()
            .all(|e| e.parent < 2 && (2..4).contains(&e.child)));
        // New frames link onto the shifted indices.
        g.begin_frame();
        let n = g.add_node(node(6));
        g.link(3, n, &m);
        assert_eq!(n, 4);
        assert_eq!(g.nodes()[3].children, vec![4]);
    }

    #[test]
    fn merge_then_split_gives_five_segments_and_the_events(
    ) -> std::result::Result<(), Box<dyn std::error::Error>> {
        // Frames 0-1: a and b apart; 2-3: merged m; 4-5: apart again.
        let m = Match {
            distance: 0.1,
            confidence: 0.97,
            stage: MatchStage::Support,
            overlap: 1,
        };
        let mut g = CorrespondenceGraph::default();
        let mut prev: Vec<usize> = Vec::new();
        for (frame, count) in [(0u64, 2usize), (1, 2), (2, 1), (3, 1), (4, 2), (5, 2)] {
            g.begin_frame();
            let cur: Vec<usize> = (0..count).map(|_| g.add_node(node(frame))).collect();
            for (i, &p) in prev.iter().enumerate() {
                for (j, &c) in cur.iter().enumerate() {
                    if prev.len() == 1 || cur.len() == 1 || i == j {
                        g.link(p, c, &m);
                    }
                }
            }
            prev = cur;
        }
        let segs = g.segments();
        assert_eq!(segs.len(), 5);
        let merged = segs
            .iter()
            .find(|s| s.nodes.len() == 2 && s.parents.len() == 2)
            .ok_or("no result")?;
        assert_eq!(merged.children.len(), 2);
        let ev = g.events();
        let kinds: Vec<_> = ev.iter().map(|e| e.1).collect();
        assert_eq!(kinds, vec![GraphEventKind::Merge, GraphEventKind::Split]);
        Ok(())
    }
}
