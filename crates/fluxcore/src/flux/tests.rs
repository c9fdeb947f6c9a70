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
