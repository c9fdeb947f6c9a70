//! Property-based fuzzing of the public stream entry points on arbitrary shapes, pixel
//! types and values: `FluxTensor::push`, `Segmenter::segment` and `Pipeline::update` never
//! panic, every failure is a typed error, the stream keeps working after one, and what
//! comes out is finite and shaped like what went in.
//!
//! CI runs a bounded number of cases; `PROPTEST_CASES=5000 cargo test --release -p fluxcore
//! --test fuzz` is the long run.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::{
    ColorView, FluxConfig, FluxTensor, FrameView, Pipeline, PipelineConfig, SegmentConfig,
    Segmenter,
};
use ndarray::{Array2, Array3};
use proptest::prelude::*;

/// A float pixel: ordinary values most of the time, and the edge cases now and then.
fn float_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 0.0f32..255.0,
        1 => prop::sample::select(vec![
            f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e19, -1e19, 1e8, -1e8, 0.0, f32::MIN_POSITIVE,
        ]),
        1 => any::<f32>(),
    ]
}

#[derive(Debug, Clone)]
enum Frame {
    U8(Array2<u8>),
    U16(Array2<u16>),
    F32(Array2<f32>),
}

impl Frame {
    fn view(&self) -> FrameView<'_> {
        match self {
            Frame::U8(a) => FrameView::U8(a.view()),
            Frame::U16(a) => FrameView::U16(a.view()),
            Frame::F32(a) => FrameView::F32(a.view()),
        }
    }

    fn dim(&self) -> (usize, usize) {
        self.view().dim()
    }
}

/// A frame of `h x w` (0 allowed) of one of the three pixel types.
fn frame(h: usize, w: usize) -> impl Strategy<Value = Frame> {
    let n = h * w;
    prop_oneof![
        prop::collection::vec(any::<u8>(), n)
            .prop_map(move |v| Frame::U8(Array2::from_shape_vec((h, w), v).unwrap())),
        prop::collection::vec(any::<u16>(), n)
            .prop_map(move |v| Frame::U16(Array2::from_shape_vec((h, w), v).unwrap())),
        prop::collection::vec(float_value(), n)
            .prop_map(move |v| Frame::F32(Array2::from_shape_vec((h, w), v).unwrap())),
    ]
}

/// A stream of frames, mostly of one size with a change of size or type now and then.
fn stream() -> impl Strategy<Value = Vec<Frame>> {
    (0usize..20, 0usize..24).prop_flat_map(|(h, w)| {
        prop::collection::vec(
            prop_oneof![
                6 => frame(h, w),
                1 => (0usize..6, 0usize..6).prop_flat_map(|(h, w)| frame(h, w)),
            ],
            1..16,
        )
    })
}

/// 256 cases per property, or `PROPTEST_CASES`.
fn cases() -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(), ..ProptestConfig::default() })]

    #[test]
    fn flux_push_never_panics_and_results_are_finite(frames in stream()) {
        let mut ft = FluxTensor::new(FluxConfig::default()).unwrap();
        let mut accepted = 0u64;
        for f in &frames {
            match ft.push(f.view()) {
                Ok(Some(r)) => {
                    prop_assert!(r.trace.iter().all(|v| v.is_finite()));
                    prop_assert_eq!(r.trace.dim(), r.mask.dim());
                    accepted += 1;
                }
                Ok(None) => accepted += 1,
                Err(_) => {}
            }
            prop_assert!(ft.frames_in() <= accepted);
        }
        let tail = ft.flush();
        prop_assert!(tail.iter().all(|r| r.trace.iter().all(|v| v.is_finite())));
    }

    #[test]
    fn segment_never_panics(
        f in (1usize..24, 1usize..24).prop_flat_map(|(h, w)| frame(h, w)),
        with_rgb in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let (h, w) = f.dim();
        let mut x = seed | 1;
        let mut next = move || { x ^= x << 13; x ^= x >> 7; x ^= x << 17; x };
        let motion = Array2::from_shape_fn((h, w), |_| next() % 3 == 0);
        let rgb = Array3::from_shape_fn((h, w, 3), |_| (next() % 256) as u8);
        let mut seg = Segmenter::new(SegmentConfig::default()).unwrap();
        let rgb_view = with_rgb.then(|| ColorView::U8(rgb.view()));
        if let Ok((labels, stats)) = seg.segment(f.view(), rgb_view, motion.view()) {
            prop_assert_eq!(labels.dim(), (h, w));
            let max = labels.iter().copied().max().unwrap_or(0) as usize;
            prop_assert_eq!(max, stats.regions);
            // Object regions come from the motion blobs (hole filling may add the holes):
            // nothing lies outside the bounding box of the moving pixels.
            let moving: Vec<(usize, usize)> =
                motion.indexed_iter().filter(|(_, &m)| m).map(|(i, _)| i).collect();
            for ((y, x), &l) in labels.indexed_iter() {
                if l != 0 {
                    prop_assert!(moving.iter().any(|&(my, _)| my <= y));
                    prop_assert!(moving.iter().any(|&(my, _)| my >= y));
                    prop_assert!(moving.iter().any(|&(_, mx)| mx <= x));
                    prop_assert!(moving.iter().any(|&(_, mx)| mx >= x));
                }
            }
        }
    }

    #[test]
    fn pipeline_update_never_panics(frames in stream(), rgb_pattern in prop::collection::vec(any::<bool>(), 16)) {
        let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
        for (i, f) in frames.iter().enumerate() {
            let (h, w) = f.dim();
            let rgb = Array3::from_shape_fn((h, w, 3), |(y, x, c)| ((y * 7 + x * 3 + c * 11 + i) % 256) as u8);
            let rgb_view = rgb_pattern[i % rgb_pattern.len()].then(|| ColorView::U8(rgb.view()));
            if let Ok(Some(out)) = p.update(f.view(), rgb_view) {
                prop_assert_eq!(out.motion.dim(), out.regions.dim());
                prop_assert_eq!(out.ids.dim(), out.regions.dim());
            }
        }
        let _ = p.finish();
    }
}
