//! Unit tests of the detector's stream API and memory layout.

use super::layout::{band_rows, column_tiles, RawLayout, TileColumns, LANES};
use super::*;
use ndarray::Array2;

fn moving_square(t: usize, h: usize, w: usize) -> Array3<u8> {
    Array3::from_shape_fn((t, h, w), |(f, y, x)| {
        let x0 = 5 + 2 * f;
        if (10..20).contains(&y) && (x0..x0 + 10).contains(&x) {
            200
        } else {
            40
        }
    })
}

#[test]
fn one_result_per_frame_in_order() {
    let video = moving_square(12, 40, 60);
    let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
    assert_eq!(ft.latency(), 5);
    let mut indices = Vec::new();
    for i in 0..12 {
        let r = ft
            .push(FrameView::U8(video.index_axis(ndarray::Axis(0), i)))
            .unwrap();
        if let Some(r) = r {
            indices.push(r.index);
        }
    }
    assert_eq!(indices, (0..7).collect::<Vec<_>>());
    let tail: Vec<u64> = ft.flush().iter().map(|r| r.index).collect();
    assert_eq!(tail, (7..12).collect::<Vec<_>>());
}

#[test]
fn push_into_gives_what_push_gives() {
    let video = moving_square(80, 40, 60);
    let cfg = FluxConfig::default();
    let (mut a, mut b) = (
        FluxTensor::new(cfg.clone()).unwrap(),
        FluxTensor::new(cfg).unwrap(),
    );
    let (mut trace, mut mask) = (vec![f32::NAN; 40 * 60], vec![false; 40 * 60]);
    let (mut results, mut moving) = (0, 0);
    for i in 0..80 {
        let frame = || FrameView::U8(video.index_axis(ndarray::Axis(0), i));
        let want = a.push(frame()).unwrap().map(|r| r.to_owned());
        let got = b.push_into(frame(), &mut trace, &mut mask).unwrap();
        assert_eq!(got, want.as_ref().map(|r| r.index));
        if let Some(r) = want {
            assert_eq!(r.trace.as_slice().unwrap(), &trace[..]);
            assert_eq!(r.mask.as_slice().unwrap(), &mask[..]);
            moving += usize::from(r.mask.iter().any(|&m| m));
            results += 1;
        }
    }
    assert_eq!(results, 80 - a.latency());
    assert!(moving > 20, "{moving}");
    // The streams stay in step through the end padding.
    let (ta, tb) = (a.flush(), b.flush());
    assert_eq!(ta, tb);
    let err = b
        .push_into(
            FrameView::U8(video.index_axis(ndarray::Axis(0), 0)),
            &mut trace[1..],
            &mut mask,
        )
        .unwrap_err();
    assert!(
        matches!(err, Error::OutputSize { what: "trace", .. }),
        "{err}"
    );
}

#[test]
fn strided_frames_give_what_contiguous_frames_give() {
    // Contiguous frames are read in place and copied into the raw FIFO by the bands;
    // strided ones are copied first. Mixing both must not change a bit, for every type.
    let video = moving_square(30, 40, 60);
    let wide = Array3::from_shape_fn((30, 40, 120), |(t, y, x)| video[[t, y, x / 2]]);
    let strided = wide.slice(ndarray::s![.., .., ..;2]);
    let as_u16 = video.mapv(|v| u16::from(v) * 3);
    let wide_u16 = wide.mapv(|v| u16::from(v) * 3);
    let strided_u16 = wide_u16.slice(ndarray::s![.., .., ..;2]);
    fn run<'v>(frame: impl Fn(usize) -> FrameView<'v>) -> Vec<FluxFrame> {
        let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
        let mut out: Vec<FluxFrame> = (0..30)
            .filter_map(|i| ft.push(frame(i)).unwrap().map(|r| r.to_owned()))
            .collect();
        out.extend(ft.flush());
        out
    }
    let plain = run(|i| FrameView::U8(video.index_axis(ndarray::Axis(0), i)));
    let mixed = run(|i| {
        if i % 3 == 0 {
            FrameView::U8(strided.index_axis(ndarray::Axis(0), i))
        } else {
            FrameView::U8(video.index_axis(ndarray::Axis(0), i))
        }
    });
    assert_eq!(plain.len(), 30);
    assert_eq!(plain, mixed);
    let plain = run(|i| FrameView::U16(as_u16.index_axis(ndarray::Axis(0), i)));
    let mixed = run(|i| {
        if i % 2 == 0 {
            FrameView::U16(strided_u16.index_axis(ndarray::Axis(0), i))
        } else {
            FrameView::U16(as_u16.index_axis(ndarray::Axis(0), i))
        }
    });
    assert_eq!(plain, mixed);
}

#[test]
fn short_stream_still_gets_every_result() {
    let video = moving_square(2, 20, 30);
    let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
    for i in 0..2 {
        assert!(ft
            .push(FrameView::U8(video.index_axis(ndarray::Axis(0), i)))
            .unwrap()
            .is_none());
    }
    let tail: Vec<u64> = ft.flush().iter().map(|r| r.index).collect();
    assert_eq!(tail, vec![0, 1]);
}

#[test]
fn static_scene_has_zero_trace_and_moving_square_is_found() {
    let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
    let still = Array3::from_shape_fn((8, 30, 40), |(_, y, x)| ((x * 7 + y * 3) % 50) as u8);
    let (traces, masks) = ft.process_video(VideoView::U8(still.view())).unwrap();
    assert!(traces.iter().all(|&v| v.abs() < 1e-3));
    assert!(masks.iter().all(|&m| !m));
    let video = moving_square(12, 40, 60);
    let (_, masks) = ft.process_video(VideoView::U8(video.view())).unwrap();
    let m6 = masks.index_axis(ndarray::Axis(0), 6);
    assert!(m6[[15, 17 + 5]]); // inside the square at frame 6 (x0 = 17)
    assert!(!m6[[35, 5]]);
}

#[test]
fn bad_frames_are_rejected_and_detector_stays_usable() {
    let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
    let a = Array2::<u8>::zeros((10, 12));
    ft.push(FrameView::U8(a.view())).unwrap();
    let b = Array2::<u8>::zeros((10, 13));
    assert!(matches!(
        ft.push(FrameView::U8(b.view())),
        Err(Error::ShapeMismatch { .. })
    ));
    let c = Array2::<u16>::zeros((10, 12));
    assert!(matches!(
        ft.push(FrameView::U16(c.view())),
        Err(Error::DtypeMismatch { .. })
    ));
    let mut d = Array2::<f32>::zeros((10, 12));
    d[[3, 4]] = f32::NAN;
    assert!(matches!(
        ft.push(FrameView::F32(d.view())),
        Err(Error::NonFinite { row: 3, col: 4, .. })
    ));
    d[[3, 4]] = f32::NEG_INFINITY;
    assert!(matches!(
        ft.push(FrameView::F32(d.view())),
        Err(Error::NonFinite { row: 3, col: 4, .. })
    ));
    d[[3, 4]] = 0.0;
    d[[2, 5]] = -2.0 * crate::frame::FLOAT_INPUT_LIMIT;
    assert!(matches!(
        ft.push(FrameView::F32(d.view())),
        Err(Error::OutOfRange { row: 2, col: 5, .. })
    ));
    let e = Array2::<u8>::zeros((0, 12));
    assert!(matches!(
        ft.push(FrameView::U8(e.view())),
        Err(Error::EmptyFrame { .. })
    ));
    assert_eq!(ft.frames_in(), 1);
    ft.push(FrameView::U8(a.view())).unwrap();
    assert_eq!(ft.flush().len(), 2);
}

#[test]
fn raw_layout_blocks_are_disjoint_and_cover_what_the_tiles_read() {
    for (h, w, n_ds, n_as) in [
        (480, 640, 5, 9),
        (101, 333, 7, 5),
        (30, 70, 3, 3),
        (1, 1, 5, 9),
    ] {
        let (r, hs) = (n_as / 2, n_ds / 2);
        let rows = band_rows(h);
        let tiles = column_tiles(w);
        let layout = RawLayout::new(h, w, rows, &tiles, r, hs);
        assert_eq!(layout.blocks.len(), h.div_ceil(rows));
        let mut used = vec![false; layout.len()];
        for (band, blocks) in layout.blocks.iter().enumerate() {
            let (y0, y1) = (band * rows, ((band + 1) * rows).min(h));
            assert_eq!(blocks.len(), tiles.len());
            for (blk, &(x0, x1)) in blocks.iter().zip(&tiles) {
                let t = TileColumns::new(x0, x1, w, r, hs);
                // The rows and columns the tile's temporal pass reads (clamped halos).
                assert_eq!((blk.dx0, blk.nd), (t.dx0, t.nd));
                assert_eq!(blk.y_lo, y0.saturating_sub(r + hs));
                assert_eq!(blk.y_lo + blk.n_rows, (y1 + r + hs).min(h));
                assert!(blk.pitch() >= blk.nd && blk.pitch() % LANES == 0);
                assert_eq!(blk.offset % LANES, 0);
                let range = blk.offset..blk.offset + blk.n_rows * blk.pitch();
                assert!(range.start >= band * layout.part);
                assert!(range.end <= (band + 1) * layout.part);
                for u in &mut used[range] {
                    assert!(!*u, "blocks overlap");
                    *u = true;
                }
            }
        }
    }
}

#[test]
fn config_is_validated() {
    for cfg in [
        FluxConfig {
            n_ds: 4,
            ..Default::default()
        },
        FluxConfig {
            n_dt: 9,
            ..Default::default()
        },
        FluxConfig {
            n_as: 8,
            ..Default::default()
        },
        FluxConfig {
            n_at: 0,
            ..Default::default()
        },
        FluxConfig {
            threshold: super::Threshold::Fixed(f32::NAN),
            ..Default::default()
        },
    ] {
        assert!(matches!(FluxTensor::new(cfg), Err(Error::Config(_))));
    }
}

/// A noisy static scene (mean `mean`, a fixed pseudo-random pattern of +-`amp` per pixel
/// and frame), `t x h x w`.
fn noisy(t: usize, h: usize, w: usize, mean: f32, amp: f32) -> Array3<f32> {
    Array3::from_shape_fn((t, h, w), |(f, y, x)| {
        let k = (f * 7919 + y * 104_729 + x * 1_299_709) as u32;
        let k = k.wrapping_mul(2_654_435_761) >> 8;
        mean + amp * (k as f32 / (1u32 << 24) as f32 * 2.0 - 1.0)
    })
}

fn traces_of<'v>(n: usize, frame: impl Fn(usize) -> FrameView<'v>) -> Vec<Array2<f32>> {
    let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
    let mut out: Vec<Array2<f32>> = (0..n)
        .filter_map(|i| ft.push(frame(i)).unwrap().map(|r| r.trace.to_owned()))
        .collect();
    out.extend(ft.flush().into_iter().map(|r| r.trace));
    out
}

/// The largest `|a - b| / (1e-4 + 1e-5 |b|)` over the pixels `keep` selects: at most 1
/// when `a` is within a few ulps of `b` (values near 1 here).
fn worst(a: &Array2<f32>, b: &Array2<f32>, keep: impl Fn(usize, usize) -> bool) -> f32 {
    let mut m = 0.0f32;
    for ((y, x), &v) in a.indexed_iter() {
        if keep(y, x) {
            m = m.max((v - b[[y, x]]).abs() / (1e-4 + 1e-5 * b[[y, x]].abs()));
        }
    }
    m
}

/// Issue #19 item 2: a spike's rounding error must not outlive it, in time (the running
/// temporal mean) or in space (the running vertical box sum, 64 rows a band here). The
/// stream with the spike must match the one without wherever the pixel's window (5 frames
/// and 6 pixels either side) does not hold it.
#[test]
fn a_spike_leaves_no_error_outside_its_window() {
    let (t, h, w) = (100, 256, 64);
    for (f0, y0, x0, value) in [(70, 10, 30, 1e6f32), (40, 100, 5, 3e7), (20, 200, 60, 1e8)] {
        let clean = noisy(t, h, w, 100.0, 3.0);
        let mut spiked = clean.clone();
        spiked[[f0, y0, x0]] = value;
        let a = traces_of(t, |i| {
            FrameView::F32(spiked.index_axis(ndarray::Axis(0), i))
        });
        let b = traces_of(t, |i| FrameView::F32(clean.index_axis(ndarray::Axis(0), i)));
        for (f, (a, b)) in a.iter().zip(&b).enumerate() {
            let in_time = f.abs_diff(f0) <= 5;
            let e = worst(a, b, |y, x| {
                !(in_time && y.abs_diff(y0) <= 6 && x.abs_diff(x0) <= 6)
            });
            assert!(
                e <= 1.0,
                "spike {value} at frame {f0}: frame {f} off by {e} tolerances"
            );
        }
    }
}

/// After a step (a region jumping by 5e4 and staying) or a saturated 16-bit pixel has left
/// the window, the trace equals that of a fresh detector fed only the frames it depends on.
#[test]
fn after_a_step_or_saturation_the_trace_is_that_of_a_fresh_detector() {
    let (t, h, w) = (90, 160, 80);
    let base = noisy(t, h, w, 1000.0, 3.0);
    let mut step = base.clone();
    step.slice_mut(ndarray::s![40.., 50..70, 20..40])
        .mapv_inplace(|v| v + 5e4);
    let saturated = base.mapv(|v| v.round() as u16);
    let mut saturated = saturated;
    saturated[[30, 20, 30]] = u16::MAX;
    let step_u16 = step.mapv(|v| v.round() as u16);
    type Video<'a> = Box<dyn Fn(usize) -> FrameView<'a> + 'a>;
    let videos: [(&str, usize, Video<'_>); 3] = [
        (
            "f32 step",
            40,
            Box::new(|i| FrameView::F32(step.index_axis(ndarray::Axis(0), i))),
        ),
        (
            "u16 step",
            40,
            Box::new(|i| FrameView::U16(step_u16.index_axis(ndarray::Axis(0), i))),
        ),
        (
            "u16 saturated",
            30,
            Box::new(|i| FrameView::U16(saturated.index_axis(ndarray::Axis(0), i))),
        ),
    ];
    for (name, f0, video) in videos {
        let all = traces_of(t, &video);
        // Frame f depends on frames f - 5 ..= f + 5; from f0 + 6 on, not on f0.
        for f in (f0 + 6..t - 5).step_by(3) {
            let fresh = traces_of(11, |i| video(f - 5 + i));
            let e = worst(&all[f], &fresh[5], |_, _| true);
            assert!(e <= 1.0, "{name}: frame {f} off by {e} tolerances");
        }
    }
}
