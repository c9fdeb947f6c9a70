//! Registration and regions of interest through the whole pipeline, on generated scenes:
//! colour frames of another size warped by a homography track like registered ones; a ROI
//! keeps objects inside it, tracked as without it, and motion outside it does not reach in.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::register::{warp_rgb_into, Homography};
use fluxcore::{
    ColorView, Error, FrameView, OwnedColor, OwnedFrameOutput, Pipeline, PipelineConfig, Rect,
};
use fluxsynth::{scene, SceneName};
use ndarray::{s, Array2, Array3, Axis};

/// RGB 640x480 to IR 320x240: scale 0.53, a 2 degree rotation, centre to centre shifted by
/// (2, -1.5) IR pixels; the colour frame covers the whole IR frame.
fn camera() -> Homography {
    let (c, s) = (2f64.to_radians().cos(), 2f64.to_radians().sin());
    let k = 0.53;
    let (cx, cy) = (319.5, 239.5);
    let (tx, ty) = (159.5 + 2.0, 119.5 - 1.5);
    Homography::new([
        [k * c, -k * s, tx - k * (c * cx - s * cy)],
        [k * s, k * c, ty - k * (s * cx + c * cy)],
        [0.0, 0.0, 1.0],
    ])
    .unwrap()
}

/// Every result of a run, `update`'s and `finish`'s.
fn run(
    mut p: Pipeline,
    n: usize,
    frame: impl Fn(usize) -> (Array2<u8>, Option<Array3<u8>>),
) -> (Vec<OwnedFrameOutput>, fluxcore::TrackingSummary) {
    let mut out = Vec::new();
    for t in 0..n {
        let (ir, rgb) = frame(t);
        let rgb_v = rgb.as_ref().map(|a| ColorView::U8(a.view()));
        if let Some(f) = p.update(FrameView::U8(ir.view()), rgb_v).unwrap() {
            out.push(f.to_owned());
        }
    }
    let (tail, summary) = p.finish().unwrap();
    out.extend(tail);
    assert_eq!(out.len(), n);
    (out, summary)
}

fn iou(a: Rect, b: Rect) -> f64 {
    let (x0, y0) = (a.x0.max(b.x0), a.y0.max(b.y0));
    let (x1, y1) = (a.x1.min(b.x1), a.y1.min(b.y1));
    let inter = x1.saturating_sub(x0) * y1.saturating_sub(y0);
    inter as f64 / (a.area() + b.area() - inter) as f64
}

#[test]
fn colour_frames_warped_by_a_homography_track_like_registered_ones() {
    let n = 100;
    let sc = scene(SceneName::Crossing, n, 240, 320, 1).unwrap();
    let h = camera();
    // The colour camera's frames: the registered ones seen through the inverse mapping.
    let big: Vec<Array3<u8>> = (0..n)
        .map(|t| {
            let small = sc.rgb.index_axis(Axis(0), t);
            let mut out = None;
            warp_rgb_into(&h.inverse(), ColorView::U8(small), (480, 640), &mut out).unwrap();
            match out {
                Some(OwnedColor::U8(a)) => a,
                _ => unreachable!(),
            }
        })
        .collect();
    let ir = |t: usize| sc.ir.index_axis(Axis(0), t).to_owned();
    let (reg, reg_sum) = run(Pipeline::new(PipelineConfig::default()).unwrap(), n, |t| {
        (ir(t), Some(sc.rgb.index_axis(Axis(0), t).to_owned()))
    });
    // Without the homography the sizes differ: an error that says so.
    let mut plain = Pipeline::new(PipelineConfig::default()).unwrap();
    let err = plain
        .update(
            FrameView::U8(sc.ir.index_axis(Axis(0), 0)),
            Some(ColorView::U8(big[0].view())),
        )
        .unwrap_err();
    assert!(
        matches!(
            err,
            Error::SizeMismatch {
                got_height: 480,
                got_width: 640,
                ..
            }
        ),
        "{err}"
    );
    let cfg = PipelineConfig {
        homography: Some(h),
        ..PipelineConfig::default()
    };
    let (warped, warped_sum) = run(Pipeline::new(cfg).unwrap(), n, |t| {
        (ir(t), Some(big[t].clone()))
    });
    // The masks follow each pixel's colour, which the two resamplings change at edges: a
    // pixel agrees when the other mask has one within a pixel of it.
    let (mut agree, mut all) = (0usize, 0usize);
    for (a, b) in reg.iter().zip(&warped) {
        assert_eq!(a.index, b.index);
        assert_eq!(b.motion.dim(), (240, 320));
        for (m, other) in [(&a.motion, &b.motion), (&b.motion, &a.motion)] {
            for ((y, x), _) in m.indexed_iter().filter(|(_, &v)| v) {
                all += 1;
                let near = (y.saturating_sub(1)..(y + 2).min(240))
                    .any(|yy| (x.saturating_sub(1)..(x + 2).min(320)).any(|xx| other[(yy, xx)]));
                agree += usize::from(near);
            }
        }
    }
    let j = agree as f64 / all as f64;
    assert!(
        j > 0.95,
        "{j:.3} of the motion masks' pixels agree within a pixel"
    );
    assert_eq!(reg_sum.trajectories.len(), warped_sum.trajectories.len());
    // Objects frame by frame: the same boxes, within a pixel or two.
    let (mut matched, mut total) = (0usize, 0usize);
    for (a, b) in reg.iter().zip(&warped) {
        for o in &a.objects {
            total += 1;
            matched += usize::from(b.objects.iter().any(|p| iou(o.bbox, p.bbox) > 0.8));
        }
    }
    assert!(
        matched as f64 >= 0.95 * total as f64,
        "{matched} of {total} objects matched"
    );
}

#[test]
fn a_roi_keeps_objects_inside_and_tracks_them_as_before() {
    let n = 120;
    let sc = scene(SceneName::Traffic, n, 240, 320, 2).unwrap();
    let frame = |t: usize| {
        (
            sc.ir.index_axis(Axis(0), t).to_owned(),
            Some(sc.rgb.index_axis(Axis(0), t).to_owned()),
        )
    };
    let half = 160;
    let roi = Array2::from_shape_fn((240, 320), |(_, x)| x < half);
    let (free, _) = run(Pipeline::new(PipelineConfig::default()).unwrap(), n, frame);
    let p = Pipeline::new(PipelineConfig::default())
        .unwrap()
        .with_roi(roi.view())
        .unwrap();
    let (watched, _) = run(p, n, frame);
    let mut outside_before = 0;
    for f in &watched {
        assert!(
            f.motion.slice(s![.., half..]).iter().all(|&m| !m),
            "frame {}",
            f.index
        );
        assert!(
            f.ids.slice(s![.., half..]).iter().all(|&l| l == 0),
            "frame {}",
            f.index
        );
        for o in &f.objects {
            assert!(o.centroid.0 < half as f64 && (o.bbox.x0 + o.bbox.x1) / 2 < half);
        }
    }
    // Objects well inside the region (a window and a closing away from its border) are
    // found as without the region.
    let (mut matched, mut total) = (0usize, 0usize);
    for (a, b) in free.iter().zip(&watched) {
        for o in &a.objects {
            if o.bbox.x1 + 12 > half {
                outside_before += usize::from(o.bbox.x0 >= half);
                continue;
            }
            total += 1;
            matched += usize::from(b.objects.iter().any(|p| iou(o.bbox, p.bbox) > 0.8));
        }
    }
    assert!(
        outside_before > 20,
        "the scene must have objects outside the region"
    );
    assert!(total > 50, "{total}");
    assert!(
        matched as f64 >= 0.95 * total as f64,
        "{matched} of {total} objects matched"
    );
}

/// Textured, noisy frames (IR and colour) with a square moving inside the left half, and
/// with `outside` a bright block moving fast just right of column 80.
fn border_scene(t: usize, outside: bool) -> (Array2<u8>, Option<Array3<u8>>) {
    let (h, w) = (120, 160);
    let noise = |y: usize, x: usize, c: usize| {
        let mut n = ((t * 7919 + y * 131 + x) as u64) << 2 | c as u64;
        n = n.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        ((n >> 40) % 7) as i32 - 3
    };
    let texture = |y: usize, x: usize| 60 + ((x / 6 + y / 9) % 3) as i32 * 15;
    let inside = |y: usize, x: usize| (40..60).contains(&y) && (10 + t..26 + t).contains(&x);
    let mover = |y: usize, x: usize| {
        outside
            && t > 0
            && (20..100).contains(&y)
            && (81 + (3 * t) % 12..93 + (3 * t) % 12).contains(&x)
    };
    let value = |y: usize, x: usize, c: usize| {
        let base = if inside(y, x) {
            190
        } else if mover(y, x) {
            250 - 40 * c as i32
        } else {
            texture(y, x)
        };
        (base + noise(y, x, c)).clamp(0, 255) as u8
    };
    let ir = Array2::from_shape_fn((h, w), |(y, x)| value(y, x, 0));
    let rgb = Array3::from_shape_fn((h, w, 3), |(y, x, c)| value(y, x, c));
    (ir, Some(rgb))
}

#[test]
fn motion_just_outside_the_roi_does_not_reach_inside() {
    let n = 40;
    let border = 80;
    let roi = Array2::from_shape_fn((120, 160), |(_, x)| x < border);
    let masks = |with_roi: bool, outside: bool| -> Vec<Array2<bool>> {
        let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
        if with_roi {
            p.set_roi(Some(roi.view())).unwrap();
        }
        let (out, _) = run(p, n, |t| border_scene(t, outside));
        out.into_iter().map(|f| &f.motion & &roi).collect()
    };
    let (quiet, busy) = (masks(true, false), masks(true, true));
    assert!(
        quiet.iter().any(|m| m.iter().any(|&v| v)),
        "the inside square moves"
    );
    assert_eq!(
        quiet, busy,
        "motion outside the region changed the mask inside it"
    );
    // Masking afterwards is not enough: without the region the block's motion reaches
    // across the border through the spatial windows.
    let (quiet, busy) = (masks(false, false), masks(false, true));
    let leaked: usize = quiet
        .iter()
        .zip(&busy)
        .map(|(a, b)| a.iter().zip(b).filter(|(x, y)| x != y).count())
        .sum();
    assert!(leaked > 100, "{leaked}");
}

#[test]
fn bad_regions_are_errors() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let empty = Array2::from_elem((120, 160), false);
    assert_eq!(
        p.set_roi(Some(empty.view())).unwrap_err(),
        Error::EmptyRoi {
            height: 120,
            width: 160
        }
    );
    let small = Array2::from_elem((60, 80), true);
    p.set_roi(Some(small.view())).unwrap();
    let (ir, rgb) = border_scene(0, false);
    let rgb = rgb.unwrap();
    let err = p
        .update(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))
        .unwrap_err();
    assert_eq!(
        err,
        Error::RoiSize {
            expected_height: 120,
            expected_width: 160,
            got_height: 60,
            got_width: 80
        }
    );
    let msg = err.to_string();
    assert!(msg.contains("60x80") && msg.contains("120x160"), "{msg}");
    // Nothing was taken: the right region works on the same pipeline.
    let roi = Array2::from_elem((120, 160), true);
    p.set_roi(Some(roi.view())).unwrap();
    assert!(p
        .update(FrameView::U8(ir.view()), Some(ColorView::U8(rgb.view())))
        .is_ok());
}

#[test]
fn a_homography_goes_through_the_config_file() {
    let cfg = PipelineConfig::from_toml_str(
        "homography = [[0.5, 0.0, 4.0], [0.0, 0.5, -2.0], [0.0, 0.0, 1.0]]\n",
    )
    .unwrap();
    assert_eq!(cfg.homography.unwrap().matrix()[0], [0.5, 0.0, 4.0]);
    let back = PipelineConfig::from_toml_str(&cfg.to_toml_string()).unwrap();
    assert_eq!(back, cfg);
    // Without one, the document is what it was.
    assert!(!PipelineConfig::default()
        .to_toml_string()
        .contains("homography"));
    let err = PipelineConfig::from_toml_str("homography = [[1, 2, 3], [2, 4, 6], [0, 0, 1]]\n")
        .unwrap_err()
        .to_string();
    assert!(err.contains("singular"), "{err}");
}
