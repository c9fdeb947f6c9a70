//! Unit tests of the level-set stage.

use super::*;

fn disk_mask(w: usize, h: usize, cx: f32, cy: f32, r: f32) -> Vec<bool> {
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            (x - cx).hypot(y - cy) <= r
        })
        .collect()
}

fn brute_signed_distance(mask: &[bool], w: usize, h: usize) -> Vec<f32> {
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            let mut best = f32::INFINITY;
            for j in 0..w * h {
                if mask[j] != mask[i] {
                    let (xx, yy) = ((j % w) as f32, (j / w) as f32);
                    best = best.min((x - xx).hypot(y - yy));
                }
            }
            if best.is_infinite() {
                best = (w + h) as f32;
            }
            if mask[i] {
                -(best - 0.5)
            } else {
                best - 0.5
            }
        })
        .collect()
}

#[test]
fn signed_distance_equals_brute_force() {
    let (w, h) = (23, 17);
    let mut state = 12345u32;
    let mask: Vec<bool> = (0..w * h)
        .map(|_| {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 28 == 0
        })
        .collect();
    let mut phi = vec![0.0; w * h];
    signed_distance_slice(&mask, w, h, &mut phi, &mut EdtScratch::default());
    let want = brute_signed_distance(&mask, w, h);
    for (a, b) in phi.iter().zip(&want) {
        assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    }
}

#[test]
fn signed_distance_of_empty_and_full_masks() {
    let mut phi = vec![0.0; 12];
    signed_distance_slice(&[false; 12], 4, 3, &mut phi, &mut EdtScratch::default());
    assert!(phi.iter().all(|&p| p == 6.5));
    signed_distance_slice(&[true; 12], 4, 3, &mut phi, &mut EdtScratch::default());
    assert!(phi.iter().all(|&p| p == -6.5));
}

#[test]
fn disk_signed_distance_is_exact_to_a_pixel() {
    let (w, h, r) = (81, 81, 25.0);
    let mask = disk_mask(w, h, 40.0, 40.0, r);
    let mut phi = vec![0.0; w * h];
    signed_distance_slice(&mask, w, h, &mut phi, &mut EdtScratch::default());
    for (i, &p) in phi.iter().enumerate() {
        let (x, y) = ((i % w) as f32, (i / w) as f32);
        let exact = (x - 40.0).hypot(y - 40.0) - r;
        assert!((p - exact).abs() <= 1.0, "at ({x}, {y}): {p} vs {exact}");
    }
}

#[test]
fn banded_distance_is_exact_within_reach() {
    let (w, h) = (40, 30);
    let mask: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            ((x * 7 + y * 3) % 11 < 4) && x > 5 && y > 3 || (x / 9 + y / 7) % 3 == 0
        })
        .collect();
    let mut exact = vec![0.0; w * h];
    signed_distance_slice(&mask, w, h, &mut exact, &mut EdtScratch::default());
    let mut near = vec![0.0; w * h];
    let reach = 4;
    signed_distance_near(
        &mask,
        w,
        h,
        reach,
        &mut near,
        OutLayout {
            start: 0,
            stride: w,
        },
        &mut NearScratch::default(),
    );
    for (a, b) in near.iter().zip(&exact) {
        assert_eq!(a.signum(), b.signum());
        if b.abs() <= reach as f32 - 0.5 {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        } else {
            assert!(a.abs() >= reach as f32 - 0.5 - 1e-5);
        }
    }
}

#[test]
fn banded_distance_is_exact_at_the_widest_band() {
    // band = 50 (the largest valid) needs reach 52: the u16 squares must not overflow.
    let (w, h) = (150, 140);
    let mask: Vec<bool> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            (x - 40.0).hypot(y - 70.0) < 12.0 || (x > 110.0 && y > 20.0 && y < 30.0)
        })
        .collect();
    let mut exact = vec![0.0; w * h];
    signed_distance_slice(&mask, w, h, &mut exact, &mut EdtScratch::default());
    let reach = 52;
    let mut near = vec![0.0; w * h];
    let layout = OutLayout {
        start: 0,
        stride: w,
    };
    signed_distance_near(
        &mask,
        w,
        h,
        reach,
        &mut near,
        layout,
        &mut NearScratch::default(),
    );
    for (a, b) in near.iter().zip(&exact) {
        if b.abs() <= reach as f32 - 0.5 {
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        } else {
            assert!(a.abs() >= reach as f32 - 0.5 - 1e-4 && a.signum() == b.signum());
        }
    }
}

fn area_radius(mask: &[bool]) -> f32 {
    (mask.iter().filter(|&&m| m).count() as f32 / std::f32::consts::PI).sqrt()
}

#[test]
fn circle_shrinks_at_speed_c_plus_curvature() {
    // g = 1: dr/dt = -(c + 1/r) (eq. 15 with the curvature of a circle), at the largest
    // time step the solver takes (0.5: the propagation and curvature bounds meet).
    let (w, h, r0) = (101, 101, 40.0f32);
    let mask = disk_mask(w, h, 50.0, 50.0, r0);
    let g = vec![1.0f32; w * h];
    let cfg = ContourConfig {
        max_iterations: 40,
        convergence: 0.0,
        ..ContourConfig::default()
    };
    let mut solver = ContourSolver::default();
    let mut out = vec![false; w * h];
    let stats = solver.evolve(&g, w, h, &mask, &cfg, &mut out);
    assert_eq!(stats.iterations, 40);
    let t = stats.dt * stats.iterations as f32;
    // Integrate dr/dt = -(c + 1/r) numerically.
    let (mut r, steps) = (area_radius(&mask), 10_000);
    for _ in 0..steps {
        r -= (cfg.c + 1.0 / r) * t / steps as f32;
    }
    let got = area_radius(&out);
    assert!((got - r).abs() < 1.0, "radius {got}, expected {r}");
    assert!(got < area_radius(&mask) - 5.0);
}

#[test]
fn contour_started_outside_a_strong_edge_stops_on_it() {
    // A bright disk of radius 12: g = exp(-|grad|) is ~0 on its rim.
    let (w, h) = (61, 61);
    let object = disk_mask(w, h, 30.0, 30.0, 12.0);
    let img: Vec<f32> = object
        .iter()
        .map(|&o| if o { 200.0 } else { 50.0 })
        .collect();
    let ir = ndarray::Array2::from_shape_vec((h, w), img).unwrap();
    let edges = crate::edges::EdgeIndicators::new(crate::edges::EdgeConfig::default()).unwrap();
    let maps = edges
        .compute(crate::frame::FrameView::F32(ir.view()), None)
        .unwrap();
    let g: Vec<f32> = maps.g_f.iter().copied().collect();
    let init = disk_mask(w, h, 30.0, 30.0, 22.0);
    let mut solver = ContourSolver::default();
    let mut out = vec![false; w * h];
    let stats = solver.evolve(&g, w, h, &init, &ContourConfig::default(), &mut out);
    assert!(stats.converged, "{stats:?}");
    let r = area_radius(&out);
    assert!((r - 12.5).abs() < 1.5, "stopped at radius {r}");
    // It also stays there: twice the iterations change nothing material.
    let cfg = ContourConfig {
        max_iterations: 2 * stats.iterations,
        convergence: 0.0,
        ..ContourConfig::default()
    };
    let mut out2 = vec![false; w * h];
    solver.evolve(&g, w, h, &init, &cfg, &mut out2);
    assert!((area_radius(&out2) - r).abs() < 1.0);
}

#[test]
fn step_on_a_plane_moves_it_by_c_dt() {
    let (w, h) = (20, 10);
    let phi: Vec<f32> = (0..w * h).map(|i| (i % w) as f32 - 9.5).collect();
    let g = vec![1.0; w * h];
    let phi = ndarray::Array2::from_shape_vec((h, w), phi).unwrap();
    let g = ndarray::Array2::from_shape_vec((h, w), g).unwrap();
    let out = levelset_step(phi.view(), g.view(), 1.0, 0.25).unwrap();
    for y in 0..h {
        for x in 1..w - 1 {
            assert!((out[[y, x]] - phi[[y, x]] - 0.25).abs() < 1e-6);
        }
    }
    // A transposed view is the transposed grid.
    let t = levelset_step(phi.t(), g.t(), 1.0, 0.25).unwrap();
    assert_eq!(t.dim(), (w, h));
    let e = levelset_step(phi.view(), g.slice(ndarray::s![.., 1..]), 1.0, 0.25);
    assert!(matches!(e, Err(Error::ArrayShape { .. })), "{e:?}");
    let empty = ndarray::Array2::<f32>::zeros((0, 3));
    assert!(matches!(
        levelset_step(empty.view(), empty.view(), 1.0, 0.25),
        Err(Error::EmptyFrame { .. })
    ));
}

#[test]
fn signed_distance_of_views() {
    let (w, h) = (23, 17);
    let mask = disk_mask(w, h, 10.0, 8.0, 5.0);
    let mut want = vec![0.0; w * h];
    signed_distance_slice(&mask, w, h, &mut want, &mut EdtScratch::default());
    let m = ndarray::Array2::from_shape_vec((h, w), mask).unwrap();
    let mut s = EdtScratch::default();
    let mut phi = ndarray::Array2::zeros((h, w));
    signed_distance(m.view(), phi.view_mut(), &mut s).unwrap();
    assert_eq!(phi.as_slice().unwrap(), &want[..]);
    // Not row-major: the transposed mask into a transposed output.
    let mt = m.t().to_owned();
    let mut phi_t = ndarray::Array2::zeros((h, w));
    signed_distance(mt.t(), phi_t.view_mut(), &mut s).unwrap();
    assert_eq!(phi_t, phi);
    let mut out_t = ndarray::Array2::zeros((w, h));
    signed_distance(m.view(), out_t.view_mut().reversed_axes(), &mut s).unwrap();
    assert_eq!(out_t.t(), phi);
    let e = signed_distance(
        m.view(),
        ndarray::Array2::zeros((h, w + 1)).view_mut(),
        &mut s,
    );
    assert!(matches!(e, Err(Error::ArrayShape { .. })), "{e:?}");
}
