//! Helpers shared by the tracker's integration tests (`mod common;` in each test file).
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use fluxcore::track::{ObjectTracker, TrackedObject};
use fluxcore::{EdgeIndicators, FrameView};
use ndarray::Array2;

/// Frame height of the scripted scenes.
pub const H: usize = 60;
/// Frame width of the scripted scenes.
pub const W: usize = 120;

/// Rectangles (x, y, w, h) of one frame.
pub type Rects = Vec<(i64, i64, i64, i64)>;

/// The label image of `rects`: touching or overlapping rectangles are one region.
pub fn labels(rects: &[(i64, i64, i64, i64)]) -> Array2<u32> {
    let mut mask = Array2::<bool>::from_elem((H, W), false);
    for &(x, y, w, h) in rects {
        for yy in y.max(0)..(y + h).min(H as i64) {
            for xx in x.max(0)..(x + w).min(W as i64) {
                mask[(yy as usize, xx as usize)] = true;
            }
        }
    }
    let mut labels = Array2::<u32>::zeros((H, W));
    fluxcore::morphology::label_components(
        mask.view(),
        labels.view_mut(),
        &mut fluxcore::morphology::MorphScratch::default(),
    )
    .unwrap();
    labels
}

/// Tracks frame `t` of a stream: `labels` its regions, `ir` its 8-bit IR.
pub fn track<'a>(
    tracker: &'a mut ObjectTracker,
    t: usize,
    labels: &Array2<u32>,
    ir: &Array2<u8>,
    edges: &EdgeIndicators,
) -> &'a [TrackedObject] {
    tracker
        .update(
            t as u64,
            labels.view(),
            FrameView::U8(ir.view()),
            None,
            edges,
        )
        .unwrap()
}

/// A small deterministic generator (xorshift).
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }

    pub fn below(&mut self, n: u64) -> i64 {
        (self.next() % n) as i64
    }
}

/// A random scene of seed `seed`: up to 6 movers with random speeds, sizes, births and
/// deaths; some touch, some cross, and with every third seed they flicker.
pub fn random_script(seed: u64) -> impl Fn(usize) -> Rects {
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let movers: Vec<[i64; 8]> = (0..6)
        .map(|_| {
            [
                rng.below(W as u64),
                rng.below(H as u64),
                rng.below(7) - 3,
                rng.below(5) - 2,
                3 + rng.below(12),
                3 + rng.below(20),
                rng.below(60),
                rng.below(100),
            ]
        })
        .collect();
    let flicker = seed.is_multiple_of(3);
    move |t: usize| {
        let t = t as i64;
        movers
            .iter()
            .filter(|m| t >= m[6] && t < m[6] + m[7] && !(flicker && t % 7 == 3))
            .map(|m| {
                (
                    m[0] + m[2] * (t - m[6]),
                    m[1] + m[3] * (t - m[6]),
                    m[4],
                    m[5],
                )
            })
            .collect()
    }
}
