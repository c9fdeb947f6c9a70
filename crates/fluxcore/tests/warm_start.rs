//! The contours' warm start from the tracked objects' predictions (`segment.stage.warm_start`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::{FrameView, OwnedFrameOutput, Pipeline, PipelineConfig};
use ndarray::Array2;

const H: usize = 90;
const W: usize = 160;

/// A warm 20 x 12 block moving right at 2 pixels per frame; from frame 30 a second one,
/// new, 10 pixels below it, moving along with it (their motion blobs join).
fn frame(t: usize) -> Array2<u8> {
    let mut ir = Array2::<u8>::from_elem((H, W), 40);
    let x0 = 10 + 2 * t;
    for y in 20..40 {
        for x in x0..(x0 + 12).min(W) {
            ir[(y, x)] = 200;
        }
    }
    if t >= 30 {
        for y in 50..68 {
            for x in x0..(x0 + 12).min(W) {
                ir[(y, x)] = 180;
            }
        }
    }
    ir
}

fn run(warm: bool) -> Vec<OwnedFrameOutput> {
    let mut cfg = PipelineConfig::default();
    cfg.segment.stage.warm_start = warm;
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = Vec::new();
    for t in 0..56 {
        if let Some(f) = p.update(FrameView::U8(frame(t).view()), None).unwrap() {
            out.push(f.to_owned());
        }
    }
    out.extend(p.finish().unwrap().0);
    out
}

fn iou(a: &Array2<u32>, b: &Array2<u32>) -> f64 {
    let inter = a.iter().zip(b).filter(|(&x, &y)| x > 0 && y > 0).count();
    let union = a.iter().zip(b).filter(|(&x, &y)| x > 0 || y > 0).count();
    inter as f64 / union.max(1) as f64
}

#[test]
fn warm_started_contours_take_fewer_iterations_for_the_same_objects_and_find_newcomers() {
    let (cold, warm) = (run(false), run(true));
    assert_eq!(cold.len(), warm.len());
    let sum = |fs: &[OwnedFrameOutput], f: fn(&OwnedFrameOutput) -> usize| -> usize {
        fs.iter().map(f).sum()
    };
    // Off, nothing is warm-started.
    assert_eq!(sum(&cold, |f| f.segment_stats.warm_starts), 0);
    // Frames 10..30: the first block alone, tracked.
    let alone = |fs: &[OwnedFrameOutput]| -> Vec<OwnedFrameOutput> {
        fs.iter()
            .filter(|f| (10..30).contains(&f.index))
            .cloned()
            .collect()
    };
    let (cold_alone, warm_alone) = (alone(&cold), alone(&warm));
    assert!(
        sum(&warm_alone, |f| f.segment_stats.warm_starts) >= 15,
        "the tracked block is warm-started"
    );
    let (it_cold, it_warm) = (
        sum(&cold_alone, |f| f.segment_stats.iterations),
        sum(&warm_alone, |f| f.segment_stats.iterations),
    );
    assert!(
        10 * it_warm <= 7 * it_cold,
        "warm {it_warm} iterations against {it_cold} from the blobs"
    );
    for (c, w) in cold_alone.iter().zip(&warm_alone) {
        let overlap = iou(&c.regions, &w.regions);
        assert!(overlap >= 0.9, "frame {}: IoU {overlap}", c.index);
    }
    // The newcomer in the tracked block's blob is segmented as it is without the warm
    // start (moving with the block, the tracker makes it a piece of the block's object).
    let later = |fs: &[OwnedFrameOutput]| {
        fs.iter()
            .filter(|f| (36..50).contains(&f.index))
            .map(|f| f.segment_stats.regions)
            .collect::<Vec<_>>()
    };
    assert!(later(&cold).iter().all(|&n| n == 2), "{:?}", later(&cold));
    assert_eq!(later(&warm), later(&cold));
    for (c, w) in cold
        .iter()
        .zip(&warm)
        .filter(|(c, _)| (36..50).contains(&c.index))
    {
        let overlap = iou(&c.regions, &w.regions);
        assert!(overlap >= 0.9, "frame {}: IoU {overlap}", c.index);
    }
    assert!(
        sum(&warm, |f| f.segment_stats.warm_fallbacks) >= 1,
        "the newcomer made its blob start again from its boundary"
    );
}

#[test]
fn warm_start_values_are_checked() {
    for (margin, reach) in [
        (0.0, 3.0),
        (f32::NAN, 3.0),
        (0.1, 0.5),
        (0.1, f32::INFINITY),
    ] {
        let mut cfg = PipelineConfig::default();
        cfg.segment.stage.warm_margin = margin;
        cfg.segment.stage.warm_reach = reach;
        let err = Pipeline::new(cfg).unwrap_err().to_string();
        assert!(err.contains("warm_"), "{err}");
    }
    let cfg = PipelineConfig::from_toml_str("[segment.stage]\nwarm_start = true\n").unwrap();
    assert!(cfg.segment.stage.warm_start);
    // The paper's configuration never warm-starts.
    assert!(
        !PipelineConfig::preset(fluxcore::Preset::Paper)
            .segment
            .stage
            .warm_start
    );
}
