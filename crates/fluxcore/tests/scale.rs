//! The object scale: resolved from the first frame, its effect on the object-sized settings.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::{FrameView, ObjectScale, Pipeline, PipelineConfig, Preset};
use ndarray::{s, Array2};

fn blank(h: usize, w: usize) -> Array2<u8> {
    Array2::from_elem((h, w), 40)
}

#[test]
fn the_object_scale_comes_from_the_first_frame_of_each_stream() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    assert_eq!(p.object_scale(), None, "not known before a frame");
    p.update(FrameView::U8(blank(120, 160).view()), None)
        .unwrap();
    assert_eq!(p.object_scale(), Some(0.5));
    p.reset();
    assert_eq!(p.object_scale(), None);
    p.update(FrameView::U8(blank(480, 640).view()), None)
        .unwrap();
    assert_eq!(p.object_scale(), Some(2.0));
    // The configuration stays as given: its values at the reference scale.
    assert_eq!(p.config(), &PipelineConfig::default());

    let paper = Pipeline::new(PipelineConfig::preset(Preset::Paper)).unwrap();
    assert_eq!(paper.object_scale(), Some(1.0), "the paper preset keeps 1");
    let fixed = PipelineConfig {
        object_scale: ObjectScale::Fixed(1.5),
        ..PipelineConfig::default()
    };
    let mut p = Pipeline::new(fixed).unwrap();
    p.update(FrameView::U8(blank(120, 160).view()), None)
        .unwrap();
    assert_eq!(
        p.object_scale(),
        Some(1.5),
        "a fixed scale ignores the size"
    );
}

/// The areas of each trajectory of a warm `side x side` square crossing `h x w` frames, at
/// `scale`.
fn square_areas(h: usize, w: usize, side: usize, scale: ObjectScale) -> Vec<Vec<usize>> {
    let cfg = PipelineConfig {
        object_scale: scale,
        ..PipelineConfig::default()
    };
    let mut p = Pipeline::new(cfg).unwrap();
    for t in 0..50 {
        let mut ir = blank(h, w);
        let x = 4 + t;
        ir.slice_mut(s![h / 2..h / 2 + side, x..x + side]).fill(200);
        p.update(FrameView::U8(ir.view()), None).unwrap();
    }
    let (_, summary) = p.finish().unwrap();
    summary
        .trajectories
        .iter()
        .map(|tr| tr.observations.iter().map(|o| o.object.area).collect())
        .collect()
}

#[test]
fn a_small_object_in_small_frames_is_outlined_at_the_frames_scale() {
    // 4 x 4 pixels in 60 x 80 frames: a person's share of a 320x240 frame at a quarter of
    // its size. The edges' smoothing of the reference (1 pixel) spreads its edges over
    // most of it, and the contour stops well outside.
    let auto = square_areas(60, 80, 4, ObjectScale::Auto);
    assert_eq!(auto.len(), 1);
    assert!(auto[0].iter().all(|&a| a == 16), "{auto:?}");
    let reference = square_areas(60, 80, 4, ObjectScale::Fixed(1.0));
    assert_eq!(reference.len(), 1);
    assert!(reference[0].iter().all(|&a| a >= 48), "{reference:?}");
}

#[test]
fn a_blip_in_large_frames_is_dropped_at_the_frames_scale() {
    // 4 x 4 pixels in 480 x 640 frames: a sixteenth of the least area of a track there.
    assert_eq!(square_areas(480, 640, 4, ObjectScale::Auto).len(), 0);
    assert_eq!(square_areas(480, 640, 4, ObjectScale::Fixed(1.0)).len(), 1);
}

#[test]
fn object_scale_reads_from_toml_and_bad_values_name_it() {
    let cfg = PipelineConfig::from_toml_str("object_scale = 2\n[track]\nmax_coast = 3\n").unwrap();
    assert_eq!(cfg.object_scale, ObjectScale::Fixed(2.0));
    let back = PipelineConfig::from_toml_str(&cfg.to_toml_string()).unwrap();
    assert_eq!(back, cfg);
    let auto = PipelineConfig::from_toml_str("object_scale = \"auto\"\n").unwrap();
    assert_eq!(auto.object_scale, ObjectScale::Auto);
    let paper = PipelineConfig::from_toml_str("preset = \"paper\"\n").unwrap();
    assert_eq!(paper.object_scale, ObjectScale::Fixed(1.0));
    for bad in [
        "object_scale = 0",
        "object_scale = -2.5",
        "object_scale = \"big\"",
    ] {
        let err = PipelineConfig::from_toml_str(bad).unwrap_err().to_string();
        assert!(err.contains("object_scale"), "{bad}: {err}");
    }
    let nan = PipelineConfig {
        object_scale: ObjectScale::Fixed(f64::NAN),
        ..PipelineConfig::default()
    };
    let err = Pipeline::new(nan).unwrap_err().to_string();
    assert!(err.contains("object_scale"), "{err}");
}

#[test]
fn a_value_that_the_scale_takes_out_of_range_is_an_error_naming_the_scale() {
    let mut cfg = PipelineConfig::default();
    cfg.segment.stage.min_area = 400_000;
    let mut p = Pipeline::new(cfg).unwrap();
    let err = p
        .update(FrameView::U8(blank(480, 640).view()), None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("min_area") && err.contains("object_scale 2.00"),
        "{err}"
    );
    assert_eq!(p.frames_in(), 0);
    // The reference's size needs no scaling: the same pipeline takes it.
    p.update(FrameView::U8(blank(240, 320).view()), None)
        .unwrap();
    assert_eq!(p.object_scale(), Some(1.0));
}

#[test]
fn areas_follow_the_square_of_the_scale_and_the_smoothing_only_shrinks() {
    let d = PipelineConfig::default();
    let big = d.for_object_scale(3.0);
    assert_eq!(big.flux.min_area, 9 * d.flux.min_area);
    assert_eq!(
        big.segment.split.min_part_area,
        9 * d.segment.split.min_part_area
    );
    assert_eq!(big.segment.edges.sigma, d.segment.edges.sigma);
    // Pixel-level settings are kept.
    assert_eq!(big.flux.closing_radius, d.flux.closing_radius);
    assert_eq!(big.segment.contour, d.segment.contour);
    assert_eq!(big.track.gate, d.track.gate);
    let tiny = d.for_object_scale(0.01);
    assert_eq!(tiny.flux.min_area, 1, "a nonzero least area stays nonzero");
    assert!(tiny.segment.edges.sigma > 0.0);
}
