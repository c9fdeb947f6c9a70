//! Motion from both modalities on generated scenes with ground truth: what the visible
//! camera adds (objects without IR contrast) and what it must not add (cast and cloud
//! shadows).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use fluxcore::{ColorView, FrameView, MotionConfig, MotionSource, Pipeline, PipelineConfig};
use fluxsynth::{scene, SceneName, CDNET_OBJECT, CDNET_SHADOW};
use ndarray::{Array2, Axis};

/// The motion masks of every frame of `name` (120 frames, 240x320, seed 1) from `source`.
fn motion_masks(name: SceneName, source: MotionSource) -> (fluxsynth::Scene, Vec<Array2<bool>>) {
    motion_masks_with(
        name,
        MotionConfig {
            source,
            ..MotionConfig::default()
        },
    )
}

fn motion_masks_with(
    name: SceneName,
    motion: MotionConfig,
) -> (fluxsynth::Scene, Vec<Array2<bool>>) {
    let s = scene(name, 120, 240, 320, 1).unwrap();
    let cfg = PipelineConfig {
        motion,
        ..PipelineConfig::default()
    };
    let mut p = Pipeline::new(cfg).unwrap();
    let mut masks = Vec::new();
    for t in 0..s.ir.len_of(Axis(0)) {
        let ir = s.ir.index_axis(Axis(0), t);
        let rgb = s.rgb.index_axis(Axis(0), t);
        if let Some(f) = p
            .update(FrameView::U8(ir), Some(ColorView::U8(rgb)))
            .unwrap()
        {
            masks.push(f.motion.to_owned());
        }
    }
    let (tail, _) = p.finish().unwrap();
    masks.extend(tail.into_iter().map(|f| f.motion));
    assert_eq!(masks.len(), 120);
    (s, masks)
}

/// Fraction of the pixels with CDnet code `code` that the masks mark as moving.
fn marked(s: &fluxsynth::Scene, masks: &[Array2<bool>], code: u8) -> f64 {
    marked_in(s, masks, &[code], 0..masks.len())
}

/// Fraction of the pixels of frames `frames` with one of the CDnet codes `codes` that the
/// masks mark as moving.
fn marked_in(
    s: &fluxsynth::Scene,
    masks: &[Array2<bool>],
    codes: &[u8],
    frames: std::ops::Range<usize>,
) -> f64 {
    let (mut hit, mut all) = (0usize, 0usize);
    for (t, m) in masks.iter().enumerate().take(frames.end).skip(frames.start) {
        for (c, &v) in s.cdnet.index_axis(Axis(0), t).iter().zip(m.iter()) {
            if codes.contains(c) {
                all += 1;
                hit += usize::from(v);
            }
        }
    }
    assert!(all > 0, "the scene has pixels of codes {codes:?}");
    hit as f64 / all as f64
}

/// Fraction of (frame, object) boxes of which at least a fifth of the object's pixels move.
fn objects_found(s: &fluxsynth::Scene, masks: &[Array2<bool>]) -> f64 {
    objects_found_in(s, masks, 0..masks.len())
}

/// [`objects_found`] over the boxes of frames `frames`.
fn objects_found_in(
    s: &fluxsynth::Scene,
    masks: &[Array2<bool>],
    frames: std::ops::Range<usize>,
) -> f64 {
    let boxes: Vec<_> = s
        .boxes
        .iter()
        .filter(|b| frames.contains(&b.frame))
        .collect();
    let found = boxes
        .iter()
        .filter(|b| {
            let labels = s.labels.index_axis(Axis(0), b.frame);
            let (mut hit, mut all) = (0usize, 0usize);
            for (l, &v) in labels.iter().zip(masks[b.frame].iter()) {
                if *l == b.id {
                    all += 1;
                    hit += usize::from(v);
                }
            }
            all > 0 && hit * 5 >= all
        })
        .count();
    found as f64 / boxes.len() as f64
}

#[test]
fn visible_motion_finds_people_without_ir_contrast() {
    let (s, ir_only) = motion_masks(SceneName::Cold, MotionSource::Ir);
    let (_, fused) = motion_masks(SceneName::Cold, MotionSource::Fused);
    let (r_ir, r_fused) = (
        marked(&s, &ir_only, CDNET_OBJECT),
        marked(&s, &fused, CDNET_OBJECT),
    );
    let (f_ir, f_fused) = (objects_found(&s, &ir_only), objects_found(&s, &fused));
    assert!(
        r_fused > r_ir + 0.2 && r_fused > 0.6,
        "object pixel recall IR {r_ir:.3}, fused {r_fused:.3}"
    );
    assert!(
        f_fused > 0.9,
        "objects found IR {f_ir:.3}, fused {f_fused:.3}"
    );
    // The visible camera alone finds them too.
    let (_, rgb) = motion_masks(SceneName::Cold, MotionSource::Rgb);
    let found_rgb = objects_found(&s, &rgb);
    assert!(
        found_rgb > 0.8,
        "objects found from the visible frames alone: {found_rgb:.3}"
    );
    // Untightened, fusion adds to the IR mask, it never removes from it.
    let union = MotionConfig {
        background_match_sigmas: 0.0,
        ..MotionConfig::default()
    };
    let (_, fused) = motion_masks_with(SceneName::Cold, union);
    for (a, b) in ir_only.iter().zip(&fused) {
        assert!(a.iter().zip(b.iter()).all(|(&i, &f)| !i || f));
    }
}

/// Fraction of the pixels the masks mark (boundary pixels aside) that belong to objects.
fn precision(s: &fluxsynth::Scene, masks: &[Array2<bool>]) -> f64 {
    let (mut object, mut all) = (0usize, 0usize);
    for (t, m) in masks.iter().enumerate() {
        for (&c, &v) in s.cdnet.index_axis(Axis(0), t).iter().zip(m.iter()) {
            if v && c != fluxsynth::CDNET_BOUNDARY {
                all += 1;
                object += usize::from(c == CDNET_OBJECT);
            }
        }
    }
    object as f64 / all.max(1) as f64
}

#[test]
fn motion_masks_are_tightened_to_what_differs_from_the_background() {
    // The flux tensor's 9x9x7 windows mark the ground around fast vehicles; where that
    // ground matches its background in colour and in IR, it leaves FGM.
    let untightened = MotionConfig {
        background_match_sigmas: 0.0,
        ..MotionConfig::default()
    };
    for name in [SceneName::Traffic, SceneName::Crossing] {
        let (s, wide) = motion_masks_with(name, untightened);
        let (_, tight) = motion_masks(name, MotionSource::Fused);
        let (p_wide, p_tight) = (precision(&s, &wide), precision(&s, &tight));
        let (r_wide, r_tight) = (
            marked(&s, &wide, CDNET_OBJECT),
            marked(&s, &tight, CDNET_OBJECT),
        );
        let (f_wide, f_tight) = (objects_found(&s, &wide), objects_found(&s, &tight));
        let scores = format!(
            "{name:?}: precision {p_wide:.3} -> {p_tight:.3}, object pixels found \
             {r_wide:.3} -> {r_tight:.3}, objects found {f_wide:.3} -> {f_tight:.3}"
        );
        assert!(p_tight > p_wide + 0.1, "{scores}");
        assert!(r_tight > r_wide - 0.01, "{scores}");
        assert!(f_tight > f_wide - 0.01, "{scores}");
    }
}

#[test]
fn visible_motion_leaves_cast_and_cloud_shadows_out() {
    let (s, ir_only) = motion_masks(SceneName::Shadows, MotionSource::Ir);
    let (_, fused) = motion_masks(SceneName::Shadows, MotionSource::Fused);
    // Every visible change counts: no ratio is that of light.
    let no_light_test = MotionConfig {
        light_min_ratio: 1.0,
        light_max_ratio: 1.0,
        ..MotionConfig::default()
    };
    let (_, unfiltered) = motion_masks_with(SceneName::Shadows, no_light_test);
    let sh_ir = marked(&s, &ir_only, CDNET_SHADOW);
    let sh_fused = marked(&s, &fused, CDNET_SHADOW);
    let sh_unfiltered = marked(&s, &unfiltered, CDNET_SHADOW);
    assert!(
        sh_fused < sh_ir + 0.02,
        "shadow pixels marked: IR {sh_ir:.3}, fused {sh_fused:.3}"
    );
    // The visible flux does see the shadows move: the light test is what removes them.
    assert!(
        sh_unfiltered > sh_ir + 0.1,
        "shadow pixels marked: IR {sh_ir:.3}, without the light test {sh_unfiltered:.3}"
    );
    // Background away from objects and shadows stays still (the cloud shadow is a light change).
    let bg_ir = marked(&s, &ir_only, fluxsynth::CDNET_BACKGROUND);
    let bg_fused = marked(&s, &fused, fluxsynth::CDNET_BACKGROUND);
    assert!(
        bg_fused < bg_ir + 0.01,
        "background marked: IR {bg_ir:.4}, fused {bg_fused:.4}"
    );
    // And the objects stay found.
    assert!(objects_found(&s, &fused) >= objects_found(&s, &ir_only));
}

#[test]
fn ir_agreement_finds_dark_clothes_and_leaves_shadows_out() {
    // Untightened, so that the masks differ by what the agreement adds alone.
    let agree = MotionConfig {
        background_match_sigmas: 0.0,
        ..MotionConfig::default()
    };
    let off = MotionConfig {
        ir_agreement_sigmas: 0.0,
        ..agree
    };
    assert!(agree.ir_agreement_sigmas > 0.0);
    // Dark trousers on light paving pass the light test; a noisy IR sensor hides them from
    // the IR flux, but they are warmer than the ground.
    let (s, plain) = motion_masks_with(SceneName::Noisy, off);
    let (_, agreed) = motion_masks_with(SceneName::Noisy, agree);
    let (r_plain, r_agreed) = (
        marked(&s, &plain, CDNET_OBJECT),
        marked(&s, &agreed, CDNET_OBJECT),
    );
    let (sh_plain, sh_agreed) = (
        marked(&s, &plain, CDNET_SHADOW),
        marked(&s, &agreed, CDNET_SHADOW),
    );
    assert!(
        r_agreed > r_plain + 0.05,
        "object pixel recall: {r_plain:.3} without, {r_agreed:.3} with the IR agreement"
    );
    assert!(
        sh_agreed < sh_plain + 0.05,
        "shadow pixels marked: {sh_plain:.3} without, {sh_agreed:.3} with the IR agreement"
    );
    // Cast and cloud shadows leave the IR as it was: they stay out.
    let (s, plain) = motion_masks_with(SceneName::Shadows, off);
    let (_, agreed) = motion_masks_with(SceneName::Shadows, agree);
    let (sh_plain, sh_agreed) = (
        marked(&s, &plain, CDNET_SHADOW),
        marked(&s, &agreed, CDNET_SHADOW),
    );
    assert!(
        sh_agreed < sh_plain + 0.02,
        "shadow pixels marked: {sh_plain:.3} without, {sh_agreed:.3} with the IR agreement"
    );
    let bg = |m: &[Array2<bool>]| marked(&s, m, fluxsynth::CDNET_BACKGROUND);
    assert!(bg(&agreed) < bg(&plain) + 0.005);
}

#[test]
fn rgb_motion_without_colour_frames_is_an_error() {
    let mut cfg = PipelineConfig::default();
    cfg.motion.source = MotionSource::Rgb;
    let mut p = Pipeline::new(cfg).unwrap();
    let ir = Array2::<u8>::zeros((40, 60));
    let err = p.update(FrameView::U8(ir.view()), None).unwrap_err();
    assert!(err.to_string().contains("rgb"), "{err}");
}

#[test]
fn people_in_view_from_the_first_frame_are_found_from_the_first_frames() {
    // The camouflaged walker has no IR contrast and stands in view at frame 0: before the
    // visible background has seen the ground behind it, the ground beside it stands in.
    let (s, fused) = motion_masks(SceneName::Camouflage, MotionSource::Fused);
    let early = objects_found_in(&s, &fused, 0..8);
    assert!(early > 0.95, "objects found in frames 0-7: {early:.3}");
    // The shadows in view from the start still stay out.
    let (s, ir_only) = motion_masks(SceneName::Shadows, MotionSource::Ir);
    let (_, fused) = motion_masks(SceneName::Shadows, MotionSource::Fused);
    let still = [CDNET_SHADOW, fluxsynth::CDNET_BACKGROUND];
    let early_shadow = |m: &[Array2<bool>]| marked_in(&s, m, &still, 0..8);
    let (sh_ir, sh_fused) = (early_shadow(&ir_only), early_shadow(&fused));
    assert!(
        sh_fused < sh_ir + 0.005,
        "shadow and background pixels marked in frames 0-7: IR {sh_ir:.4}, fused {sh_fused:.4}"
    );
}
