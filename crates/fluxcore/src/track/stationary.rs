//! Objects that stop (beyond the paper, [`TrackConfig::stationary`]).
//!
//! The flux tensor sees motion only: a person who stops fades out of `FGM` within a few
//! frames, and the paper's tracker coasts, then ends the track. Here a slow per-pixel
//! background model of the IR, updated only where no object is (so that a stopped object
//! does not fade into it), tells whether a track's appearance is still where it stopped:
//!
//! - **Stop.** A track that finds no region, or only a part of one (at most three quarters
//!   of its recent masks' area and less than half of the held mask below: what still moves
//!   of an object that stops, its legs, or a compressed video's flicker on its edges), that
//!   was seen moving (at least `min_duration` frames, `min_displacement` pixels from where
//!   it started) gets a *held mask*: the pixels connected to those of its recent masks where
//!   the IR differs from the background by more than [`CONTRAST_SIGMAS`] noise sigmas,
//!   and that belong to no other object (those seen in this frame, those standing, and the
//!   last masks of the other tracks not seen now: two people who stop touching each keep
//!   their own pixels, where the first one's mask grew into the second's before). When that
//!   mask covers at
//!   least half of its recent area, its contrast (mean of `IR - background` over the mask,
//!   minus the same over a ring around it, which cancels a change of the camera's offset)
//!   is clear, and its centroid moved at most `stationary_max_speed` pixels per frame since
//!   the previous frame's try (the Kalman speed says nothing: motion dies abruptly), the
//!   track stops in the frame of that try: event `Stop`, state
//!   [`TrackState::Stationary`], its filter restarted at rest on the mask's centroid.
//! - **Standing.** Every frame the track finds no region, the contrast of the held mask is
//!   measured again; while at least `stationary_keep` of the contrast at the stop is left,
//!   the track is reported with its held mask (no coasting limit). When it is not, the
//!   track coasts as any other and ends after `max_coast` frames: an object that left
//!   without being seen leaving leaves no ghost behind.
//! - **Start.** When a region takes the track alone again (motion at its place) and covers
//!   at least half of the held mask, the same track moves on: event `Start`. A smaller
//!   region there (the first moving limbs, noise) is not a start: the track is reported with
//!   its held mask.
//!
//! Things that were never seen moving (hot lamps, warm windows) never become tracks: tracks
//! are born from motion regions only, and a track must have moved to stop.

use std::collections::VecDeque;

use ndarray::ArrayView2;
use rayon::prelude::*;

use super::kalman::Kalman;
use super::region::SupportMap;
use super::types::{Event, EventKind, Observation, Track, TrackState, TrackedObject};
use super::{ObjectTracker, TrackConfig};
use crate::dispatch;
use crate::frame::{FrameView, Pixel};
use crate::segment::{FusedEdges, IrBackground};

/// A pixel belongs to a stopped object when its IR differs from the background by more
/// than this many noise sigmas.
pub const CONTRAST_SIGMAS: f32 = 3.0;
/// Masks of the last frames a track was seen alone in, for its held mask.
const RECENT: usize = 4;
/// Width of the ring around a held mask whose IR is the reference of its contrast, pixels.
const RING: usize = 3;
/// Fewest pixels a held mask and its ring need.
const MIN_PIXELS: usize = 8;

/// A slow per-pixel model of the IR background (the running mean of the frames, updated
/// only at pixels no object covers), and the sensor's noise measured on it.
#[derive(Debug, Clone, Default)]
pub(super) struct Background {
    mean: Vec<f32>,
    /// Whether a pixel has been seen free of objects: until then its model is unknown (an
    /// object present from the first frame must not stay in the model as a ghost).
    known: Vec<bool>,
    height: usize,
    width: usize,
    /// Frames seen so far (the first ones are averaged at once).
    frames: u32,
    /// Mean absolute difference of the frame and the model outside objects, times
    /// `sqrt(pi / 2)`: the noise's standard deviation (and the model's error).
    sigma: f32,
    /// Each chunk's sum of absolute differences and count, kept from frame to frame.
    partial: Vec<(f64, usize)>,
}

impl Background {
    /// `value - model` at image index `i`; 0 where the model is not known yet.
    #[inline]
    fn diff(&self, i: usize, value: f32) -> f32 {
        match (self.known.get(i), self.mean.get(i)) {
            (Some(true), Some(m)) => value - m,
            _ => 0.0,
        }
    }

    /// Folds the frame into the model outside objects (`ids == 0`) at rate `rate` (faster
    /// in the first frames: a running average).
    fn update<T: Pixel>(&mut self, ir: ArrayView2<'_, T>, ids: &[u32], rate: f32) {
        let (h, w) = ir.dim();
        if self.mean.len() != h * w || self.height != h || self.width != w {
            self.mean = ir.iter().map(|v| v.to_f32()).collect();
            self.known = ids.iter().map(|&id| id == 0).collect();
            (self.height, self.width, self.frames, self.sigma) = (h, w, 1, 0.0);
            return;
        }
        self.frames = self.frames.saturating_add(1);
        let a = rate.max(1.0 / self.frames as f32);
        let ir = ir.as_standard_layout();
        let Some(values) = ir.as_slice() else {
            return; // unreachable: a standard-layout array is a slice
        };
        // Fixed chunks, their sums added in order: the same result on any number of threads.
        self.mean
            .par_chunks_mut(UPDATE_CHUNK)
            .zip(self.known.par_chunks_mut(UPDATE_CHUNK))
            .zip(values.par_chunks(UPDATE_CHUNK))
            .zip(ids.par_chunks(UPDATE_CHUNK))
            .map(|(((mean, known), values), ids)| fold_frame(mean, known, values, ids, a))
            .collect_into_vec(&mut self.partial);
        let (dev, n) = self
            .partial
            .iter()
            .fold((0.0f64, 0usize), |(d, n), &(pd, pn)| (d + pd, n + pn));
        if n > 0 {
            self.sigma = (dev / n as f64 * (std::f64::consts::PI / 2.0).sqrt()) as f32;
        }
    }

    /// The smallest IR difference from the background that marks an object's pixel.
    fn threshold(&self) -> f32 {
        (CONTRAST_SIGMAS * self.sigma).max(f32::EPSILON)
    }
}

/// Pixels per parallel task of the background update.
const UPDATE_CHUNK: usize = 1 << 15;

/// Folds one chunk of a frame into the model outside objects; the sum of the absolute
/// differences there and their number.
fn fold_frame<T: Pixel>(
    mean: &mut [f32],
    known: &mut [bool],
    values: &[T],
    ids: &[u32],
    rate: f32,
) -> (f64, usize) {
    let (mut dev, mut n) = (0.0f64, 0usize);
    let pixels = mean.iter_mut().zip(known.iter_mut()).zip(values);
    for (((m, known), &v), &id) in pixels.zip(ids) {
        if id != 0 {
            continue;
        }
        if !*known {
            (*m, *known) = (v.to_f32(), true);
            continue;
        }
        let d = v.to_f32() - *m;
        dev += f64::from(d.abs());
        n += 1;
        *m += rate * d;
    }
    (dev, n)
}

/// What the stationary stage remembers of one track.
#[derive(Debug, Clone, Default)]
pub(crate) struct Memory {
    /// Moving or standing.
    pub(super) state: TrackState,
    /// Masks of the last frames it was seen alone in.
    recent: VecDeque<SupportMap>,
    /// The mask held while it stands.
    held: SupportMap,
    held_centroid: (f64, f64),
    /// Contrast of the held mask at the stop.
    contrast: f32,
    /// Where it seemed to stand the last frame it found no region (or a part) while moving.
    candidate: Option<Candidate>,
    /// Whether it has stood (been held on its own mask) at some time.
    pub(super) stood: bool,
}

impl Memory {
    /// The largest area of the recent masks (0 before any).
    fn recent_area(&self) -> usize {
        self.recent.iter().map(|r| r.area).max().unwrap_or(0)
    }
}

/// A held mask found in one frame, to be confirmed in the next.
#[derive(Debug, Clone)]
struct Candidate {
    frame: u64,
    mask: SupportMap,
    centroid: (f64, f64),
}

/// What a stop test reads of the frame: its IR, the background model and the pixels other
/// objects claim.
#[derive(Clone, Copy)]
struct Seen<'f, 'c> {
    ir: FrameView<'f>,
    bg: &'c Background,
    claims: Claims<'c>,
}

/// The buffers of a held mask's flood fill, kept from frame to frame.
#[derive(Debug, Clone, Default)]
pub(super) struct Flood {
    /// The pixels of the mask's window taken so far.
    on: Vec<bool>,
    /// Pixels taken whose neighbours are still to be visited.
    stack: Vec<(usize, usize)>,
}

/// Which pixels belong to objects in this frame: those of the id image (the tracks seen,
/// and those standing already), and the last masks of the tracks not seen (`u32::MAX`
/// where two of them overlap), which may be standing there unseen.
#[derive(Clone, Copy)]
struct Claims<'a> {
    ids: &'a [u32],
    unseen: &'a [u32],
}

impl Claims<'_> {
    /// Whether pixel `i` belongs to no object but, perhaps, `own`.
    fn free(&self, i: usize, own: u32) -> bool {
        let of = |v: Option<&u32>| v.is_none_or(|&v| v == 0 || v == own);
        of(self.ids.get(i)) && (of(self.unseen.get(i)) || self.unseen.get(i) == Some(&u32::MAX))
    }
}

/// Mean of `IR - background` over a mask minus the same over a ring around it (ring pixels
/// of other objects left out, [`Claims`]); `None` when either has too few pixels.
fn contrast(
    mask: &SupportMap,
    ir: FrameView<'_>,
    bg: &Background,
    claims: Claims<'_>,
    own: u32,
) -> Option<f32> {
    let (h, w) = (bg.height, bg.width);
    let r = mask.rect;
    let outer = r.expand_clipped(RING, h, w);
    let (mut si, mut ni, mut so, mut no) = (0.0f64, 0usize, 0.0f64, 0usize);
    for y in outer.y0..outer.y1 {
        for x in outer.x0..outer.x1 {
            let i = y * w + x;
            let d = f64::from(bg.diff(i, ir.value(y, x)));
            if mask.contains(y as i64, x as i64) {
                si += d;
                ni += 1;
            } else if claims.free(i, own) {
                so += d;
                no += 1;
            }
        }
    }
    (ni >= MIN_PIXELS && no >= MIN_PIXELS).then(|| (si / ni as f64 - so / no as f64) as f32)
}

/// The object's pixels where it stopped: the pixels connected (4-neighbours) to those of
/// the union of its recent `masks` where the IR differs from the background by more than
/// the threshold, with the sign of most of them, within the union's box grown by a quarter
/// of its size, and not of another object.
fn held_mask(
    masks: &VecDeque<SupportMap>,
    ir: FrameView<'_>,
    bg: &Background,
    claims: Claims<'_>,
    own: u32,
    flood: &mut Flood,
) -> SupportMap {
    let mut out = SupportMap::default();
    let Some(first) = masks.front() else {
        return out;
    };
    let union = masks.iter().fold(first.rect, |r, m| r.union(&m.rect));
    let grow = (union.height().max(union.width()) / 4).max(2);
    let rect = union.expand_clipped(grow, bg.height, bg.width);
    let (w, tau) = (bg.width, bg.threshold());
    let diff = |y: usize, x: usize| bg.diff(y * w + x, ir.value(y, x));
    let free = |i: usize| claims.free(i, own);
    let (mut warm, mut cold) = (0usize, 0usize);
    for y in union.y0..union.y1 {
        for x in union.x0..union.x1 {
            if masks.iter().any(|m| m.contains(y as i64, x as i64)) {
                let d = diff(y, x);
                warm += usize::from(d > tau);
                cold += usize::from(d < -tau);
            }
        }
    }
    let sign = if warm >= cold { 1.0 } else { -1.0 };
    let rw = rect.width();
    let local = |y: usize, x: usize| (y - rect.y0) * rw + (x - rect.x0);
    let Flood { on, stack } = flood;
    on.clear();
    on.resize(rect.area(), false);
    stack.clear();
    for y in union.y0..union.y1 {
        for x in union.x0..union.x1 {
            let inside = masks.iter().any(|m| m.contains(y as i64, x as i64));
            if inside && free(y * w + x) && sign * diff(y, x) > tau {
                on[local(y, x)] = true;
                stack.push((y, x));
            }
        }
    }
    while let Some((y, x)) = stack.pop() {
        let mut visit = |yy: usize, xx: usize| {
            let l = local(yy, xx);
            if !on[l] && free(yy * w + xx) && sign * diff(yy, xx) > tau {
                on[l] = true;
                stack.push((yy, xx));
            }
        };
        if y > rect.y0 {
            visit(y - 1, x);
        }
        if y + 1 < rect.y1 {
            visit(y + 1, x);
        }
        if x > rect.x0 {
            visit(y, x - 1);
        }
        if x + 1 < rect.x1 {
            visit(y, x + 1);
        }
    }
    out.fill_from(rect, w, |i| on[local(i / w, i % w)]);
    out.tighten();
    out
}

impl ObjectTracker {
    /// The IR background model as the segmentation's IR hold reads it, with the ids of the
    /// tracks standing still (written into `standing`); `None` before the model has seen
    /// two frames (or with [`TrackConfig::stationary`](super::TrackConfig::stationary)
    /// off, which leaves it unused).
    pub(crate) fn ir_background<'a>(
        &'a self,
        standing: &'a mut Vec<u32>,
    ) -> Option<IrBackground<'a>> {
        let bg = &self.background;
        if bg.frames < 2 || bg.sigma <= 0.0 {
            return None;
        }
        standing.clear();
        standing.extend(
            self.tracks
                .iter()
                .filter(|t| t.still.state == TrackState::Stationary)
                .map(|t| t.id as u32),
        );
        Some(IrBackground {
            mean: &bg.mean,
            known: &bg.known,
            sigma: bg.sigma,
            ids: self.id_labels.as_slice()?,
            standing,
            width: bg.width,
            height: bg.height,
        })
    }

    /// The stationary stage of one frame (see the module docs), after the observations of
    /// the moving tracks and before the events; then the background update. Does nothing
    /// unless [`TrackConfig::stationary`](super::TrackConfig::stationary) is set.
    pub(super) fn hold_stationary(
        &mut self,
        frame: u64,
        group_of: &[usize],
        edges: &FusedEdges<'_, '_, '_>,
        width: usize,
    ) {
        if !self.cfg.stationary {
            return;
        }
        let ir = edges.ir();
        let Some(ids) = self.id_labels.as_slice_mut() else {
            return; // unreachable: the tracker allocates it in standard layout
        };
        let c = self.cfg;
        let bg = &self.background;
        let warm = bg.frames >= 2;
        // A neighbour that stops beside one not seen now (both standing still, say) does not
        // take its pixels into its held mask: the other may be standing there too.
        let (unseen, painted) = (&mut self.scratch.unseen, &mut self.scratch.unseen_rects);
        if unseen.len() != ids.len() {
            unseen.clear();
            unseen.resize(ids.len(), 0);
        }
        painted.clear();
        for t in self.tracks.iter().filter(|t| !t.absorbed && t.missed > 0) {
            painted.push(t.template.rect);
            let id = t.id as u32;
            paint(unseen, width, &t.template, |v| {
                if v == 0 || v == id {
                    id
                } else {
                    u32::MAX
                }
            });
        }
        let (unseen, flood) = (&self.scratch.unseen[..], &mut self.scratch.flood);
        for (k, t) in self.tracks.iter_mut().enumerate() {
            if t.absorbed || group_of.get(k).is_some_and(|&g| g != usize::MAX) {
                continue;
            }
            let own = t.id as u32;
            let seen_now = t.missed == 0 && t.observations.last().is_some_and(|o| o.frame == frame);
            if seen_now {
                let m = &mut t.still;
                if m.state == TrackState::Stationary {
                    if 2 * t.support.area >= m.held.area {
                        m.state = TrackState::Moving;
                        self.events.push(Event {
                            frame,
                            kind: EventKind::Start,
                            ids: vec![t.id],
                        });
                    } else {
                        // Not a start yet: report the held mask instead of the region.
                        stand_instead(t, frame, &mut self.objects, ids, width);
                        continue;
                    }
                }
                if warm && t.still.state == TrackState::Moving && in_part(t) {
                    let claims = Claims { ids, unseen };
                    if try_stop(
                        t,
                        frame,
                        Seen { ir, bg, claims },
                        &c,
                        &mut self.events,
                        flood,
                    ) {
                        // It stood there already: the region was what still moved of it.
                        stand_instead(t, frame, &mut self.objects, ids, width);
                        continue;
                    }
                } else {
                    t.still.candidate = None;
                }
                let m = &mut t.still;
                if m.recent.len() == RECENT {
                    m.recent.pop_front();
                }
                m.recent.push_back(t.support.clone());
                continue;
            }
            if !warm || t.missed == 0 {
                continue;
            }
            let m = &mut t.still;
            match m.state {
                TrackState::Moving => {
                    let claims = Claims { ids, unseen };
                    if !try_stop(
                        t,
                        frame,
                        Seen { ir, bg, claims },
                        &c,
                        &mut self.events,
                        flood,
                    ) {
                        continue;
                    }
                }
                TrackState::Stationary => {
                    let claims = Claims { ids, unseen };
                    let Some(k1) = contrast(&m.held, ir, bg, claims, own) else {
                        continue;
                    };
                    if k1 * m.contrast.signum() < c.stationary_keep * m.contrast.abs() {
                        continue;
                    }
                    t.kalman.update(m.held_centroid, c.measurement_sigma);
                }
            }
            stand(t, frame, &mut self.objects, ids, width);
        }
        let rate = c.background_rate;
        // Zero again where painted: the buffer stays zero between frames.
        let unseen = &mut self.scratch.unseen;
        for r in &self.scratch.unseen_rects {
            for y in r.y0..r.y1 {
                if let Some(row) = unseen.get_mut(y * width + r.x0..y * width + r.x1) {
                    row.fill(0);
                }
            }
        }
        dispatch!(ir, a => self.background.update(a, ids, rate));
    }
}

/// The stop test of a moving track (the module docs): a held mask with a clear contrast
/// where it stood in the previous try. `seen` is the area of the region it found in this
/// frame, if any: a stop then needs a held mask more than twice as large. True when it
/// stopped (state, filter and event set; its last moving observations inside the held
/// mask rewritten with it).
fn try_stop(
    t: &mut Track,
    frame: u64,
    seen_in: Seen<'_, '_>,
    c: &TrackConfig,
    events: &mut Vec<Event>,
    flood: &mut Flood,
) -> bool {
    let Seen { ir, bg, claims } = seen_in;
    let own = t.id as u32;
    let seen = (t.missed == 0).then_some(t.support.area);
    let m = &mut t.still;
    let moved = t.observations.len() >= c.min_duration
        && match (t.observations.first(), t.observations.last()) {
            (Some(a), Some(b)) => {
                let ((x0, y0), (x1, y1)) = (a.object.centroid, b.object.centroid);
                (x1 - x0).hypot(y1 - y0) >= f64::from(c.min_displacement)
            }
            _ => false,
        };
    if !moved || m.recent.is_empty() {
        return false;
    }
    let held = held_mask(&m.recent, ir, bg, claims, own, flood);
    if seen.is_some_and(|area| 2 * area >= held.area) {
        // Most of what stands there is seen moving: it moves.
        m.candidate = None;
        return false;
    }
    let found = held.centroid().filter(|_| 2 * held.area >= m.recent_area());
    let k0 = found.and_then(|_| contrast(&held, ir, bg, claims, own));
    let (Some(centroid), Some(k0)) = (found, k0) else {
        m.candidate = None;
        return false;
    };
    if k0.abs() <= bg.threshold() {
        m.candidate = None;
        return false;
    }
    // Stopped when it stands where it stood in the previous try.
    let still = m.candidate.as_ref().is_some_and(|cand| {
        let dt = frame.saturating_sub(cand.frame).max(1) as f64;
        let (x0, y0) = cand.centroid;
        (centroid.0 - x0).hypot(centroid.1 - y0) <= c.stationary_max_speed * dt
    });
    let Some(cand) = m.candidate.take().filter(|_| still) else {
        m.candidate = Some(Candidate {
            frame,
            mask: held,
            centroid,
        });
        return false;
    };
    // The last moving frames saw what still moved of it (a leg, an arm): it
    // was standing there already.
    let near = held.rect.expand_clipped(RING, bg.height, bg.width);
    for o in t.observations.iter_mut().rev().take(RECENT) {
        let b = o.object.bbox;
        let inside = b.y0 >= near.y0 && b.x0 >= near.x0 && b.y1 <= near.y1 && b.x1 <= near.x1;
        if o.object.in_group || !inside || 2 * o.object.area >= held.area {
            break;
        }
        o.object = report(t.id, &held, centroid);
    }
    // The frame of the first try was already standing.
    if t.observations.last().is_some_and(|o| o.frame < cand.frame) {
        let o = report(t.id, &cand.mask, cand.centroid);
        t.observations.push(Observation {
            frame: cand.frame,
            object: o,
        });
    }
    m.state = TrackState::Stationary;
    m.stood = true;
    m.contrast = k0;
    m.held = held;
    m.held_centroid = centroid;
    t.kalman = Kalman::new(
        centroid,
        (0.0, 0.0),
        c.measurement_sigma,
        c.measurement_sigma,
        c.accel_sigma,
    );
    events.push(Event {
        frame: cand.frame,
        kind: EventKind::Stop,
        ids: vec![t.id],
    });
    true
}

/// Whether the region a moving track found is much smaller than its recent masks (three
/// quarters of the largest or less), so that it may be what still moves of a stopping object.
fn in_part(t: &Track) -> bool {
    4 * t.support.area <= 3 * t.still.recent_area()
}

/// Standing: the track is reported in `frame` with its held mask (into its observations,
/// `objects` and the id image), not missed.
fn stand(
    t: &mut Track,
    frame: u64,
    objects: &mut Vec<TrackedObject>,
    ids: &mut [u32],
    width: usize,
) {
    let m = &t.still;
    t.missed = 0;
    t.support.clone_from(&m.held);
    t.template.clone_from(&m.held);
    t.template_centroid = m.held_centroid;
    let o = report(t.id, &m.held, m.held_centroid);
    t.observations.push(Observation { frame, object: o });
    objects.push(o);
    paint(
        ids,
        width,
        &m.held,
        |v| if v == 0 { t.id as u32 } else { v },
    );
}

/// [`stand`] in place of the region the track found in `frame`: the region's pixels leave
/// the id image, its observation and object are dropped.
fn stand_instead(
    t: &mut Track,
    frame: u64,
    objects: &mut Vec<TrackedObject>,
    ids: &mut [u32],
    width: usize,
) {
    let own = t.id as u32;
    paint(ids, width, &t.support, |v| if v == own { 0 } else { v });
    t.observations.pop();
    if let Some(i) = objects.iter().position(|o| o.id == t.id) {
        objects.remove(i);
    }
    stand(t, frame, objects, ids, width);
}

/// The object reported for a held mask.
fn report(id: u64, held: &SupportMap, centroid: (f64, f64)) -> TrackedObject {
    TrackedObject {
        id,
        bbox: held.rect,
        centroid,
        area: held.area,
        in_group: false,
        state: TrackState::Stationary,
    }
}

/// Sets the id image at the mask's pixels to `to(the id there)`.
fn paint(ids: &mut [u32], width: usize, mask: &SupportMap, to: impl Fn(u32) -> u32) {
    let r = mask.rect;
    let rw = r.width();
    for y in r.y0..r.y1 {
        for x in r.x0..r.x1 {
            let i = y * width + x;
            if let (Some(true), Some(v)) = (
                mask.pixels.get((y - r.y0) * rw + (x - r.x0)),
                ids.get_mut(i),
            ) {
                *v = to(*v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    /// An object standing in the first frame is not taken into the model: once it leaves,
    /// its old place shows no contrast (no ghost), and the pixels are learnt from then on.
    #[test]
    fn an_object_in_the_first_frame_leaves_no_ghost_in_the_background() {
        let (h, w) = (6, 8);
        let object = |y: usize, x: usize| (2..4).contains(&y) && (3..6).contains(&x);
        let with_object =
            Array2::from_shape_fn((h, w), |(y, x)| if object(y, x) { 200u8 } else { 50 });
        let empty = Array2::from_elem((h, w), 50u8);
        let ids: Vec<u32> = (0..h * w)
            .map(|i| u32::from(object(i / w, i % w)))
            .collect();
        let free = vec![0u32; h * w];
        let mut bg = Background::default();
        bg.update(with_object.view(), &ids, 0.02);
        let at = 2 * w + 4;
        assert_eq!(bg.diff(at, 50.0), 0.0, "unknown pixels show no contrast");
        bg.update(empty.view(), &free, 0.02);
        assert_eq!(bg.diff(at, 50.0), 0.0, "the empty place is learnt at once");
        assert_eq!(bg.diff(at, 200.0), 150.0, "an object back there stands out");
        assert_eq!(bg.diff(0, 50.0), 0.0);
    }
}
