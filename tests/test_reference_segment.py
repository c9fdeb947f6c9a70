"""Tests of the plain NumPy reference for segmentation (``fluxpy.reference_segment``).

The reference is checked against independent facts (closed forms, ``numpy.linalg``, geometry)
rather than against another implementation. No compiled code is used.
"""

from __future__ import annotations

import numpy as np
import pytest

from fluxpy import reference_segment as rs

# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _grid(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    yy, xx = np.mgrid[0:h, 0:w]
    return yy.astype(np.float64), xx.astype(np.float64)


def _disk_mask(h: int, w: int, cy: float, cx: float, r: float) -> np.ndarray:
    yy, xx = _grid(h, w)
    return (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r


def _radius_from_area(phi: np.ndarray) -> float:
    return float(np.sqrt(np.count_nonzero(phi < 0) / np.pi))


def _two_disks(gap: int, width: int, r: int = 14) -> np.ndarray:
    """Two disks of radius `r` whose centres are `2 r + gap` apart, joined by a straight bridge
    `width` pixels wide along the centre line; symmetric about the middle column."""
    h, w = 2 * r + 12, 4 * r + gap + 12
    cy, mid = h // 2, w // 2
    half = (2 * r + gap) / 2.0
    m = _disk_mask(h, w, cy, mid - half, r) | _disk_mask(h, w, cy, mid + half, r)
    yy, xx = _grid(h, w)
    m |= (np.abs(yy - cy) <= width // 2) & (np.abs(xx - mid) <= half)
    return m


# --------------------------------------------------------------------------------------------
# Smoothing and gradients
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sigma", [0.5, 1.0, 1.7, 3.0])
def test_gaussian_kernel_shape_and_sum(sigma: float) -> None:
    w = rs.gaussian_kernel(sigma)
    r = int(np.ceil(3 * sigma))
    assert w.shape == (2 * r + 1,)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(w, w[::-1])
    k = np.arange(-r, r + 1)
    np.testing.assert_allclose(w / w[r], np.exp(-(k**2) / (2 * sigma**2)), rtol=1e-12)


def test_gaussian_smooth_constant_and_sigma_zero() -> None:
    img = np.full((9, 13), 77, dtype=np.uint8)
    out = rs.gaussian_smooth(img, 2.0)
    assert out.dtype == np.float32 and out.shape == img.shape
    np.testing.assert_allclose(out, 77.0, atol=1e-4)

    rng = np.random.default_rng(0)
    noisy = rng.integers(0, 65535, size=(7, 8)).astype(np.uint16)
    same = rs.gaussian_smooth(noisy, 0.0)
    assert same.dtype == np.float32
    np.testing.assert_array_equal(same, noisy.astype(np.float32))
    with pytest.raises(ValueError):
        rs.gaussian_smooth(noisy, -1.0)


def test_gaussian_smooth_is_separable_correlation_with_edge_replication() -> None:
    rng = np.random.default_rng(1)
    img = rng.uniform(0, 255, size=(12, 15))
    sigma = 1.3
    w = rs.gaussian_kernel(sigma)
    r = (w.size - 1) // 2
    p = np.pad(img, r, mode="edge")
    expected = np.zeros_like(img)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            expected += w[dy + r] * w[dx + r] * p[r + dy : r + dy + 12, r + dx : r + dx + 15]
    np.testing.assert_allclose(rs.gaussian_smooth(img, sigma), expected, rtol=1e-5, atol=1e-3)


def test_smoothed_gradient_of_a_ramp() -> None:
    yy, xx = _grid(10, 12)
    img = 2.0 * xx - 3.0 * yy
    gx, gy = rs.smoothed_gradient(img, 0.0)
    assert gx.dtype == np.float32 and gy.dtype == np.float32
    np.testing.assert_allclose(gx[:, 1:-1], 2.0)
    np.testing.assert_allclose(gy[1:-1, :], -3.0)
    # Replicated border: half the one-sided difference.
    np.testing.assert_allclose(gx[:, [0, -1]], 1.0)
    np.testing.assert_allclose(gy[[0, -1], :], -1.5)
    # Smoothing does not change the slope of a ramp away from the border.
    sx, sy = rs.smoothed_gradient(img, 1.0)
    np.testing.assert_allclose(sx[4:-4, 4:-4], 2.0, atol=1e-5)
    np.testing.assert_allclose(sy[4:-4, 4:-4], -3.0, atol=1e-5)


# --------------------------------------------------------------------------------------------
# Edge indicators
# --------------------------------------------------------------------------------------------


def test_g_ir_constant_and_step() -> None:
    flat = np.full((20, 20), 123.0, dtype=np.float32)
    g = rs.g_ir(flat)
    assert g.dtype == np.float32
    np.testing.assert_allclose(g, 1.0)

    step = np.zeros((20, 30), dtype=np.uint8)
    step[:, 15:] = 50
    g = rs.g_ir(step)
    assert g[:, 14:16].max() < 0.1
    np.testing.assert_allclose(g[:, :8], 1.0, atol=1e-6)
    np.testing.assert_allclose(g[:, -8:], 1.0, atol=1e-6)
    assert np.all((g > 0) & (g <= 1))


def test_g_ir_contrast_scale() -> None:
    yy, xx = _grid(16, 16)
    img = 6.0 * xx  # gradient 6 everywhere in the interior
    g = rs.g_ir(img, sigma=1.0, contrast=3.0)
    np.testing.assert_allclose(g[5:-5, 5:-5], np.exp(-2.0), rtol=1e-5)


def test_tensor_eigenvalues_match_eigvalsh() -> None:
    rng = np.random.default_rng(2)
    j11 = rng.uniform(0, 5, size=(6, 7))
    j22 = rng.uniform(0, 5, size=(6, 7))
    j12 = rng.uniform(-1, 1, size=(6, 7)) * np.sqrt(j11 * j22)
    lam1, lam2 = rs.tensor_eigenvalues(j11, j12, j22)
    assert lam1.dtype == np.float32
    mats = np.stack([np.stack([j11, j12], -1), np.stack([j12, j22], -1)], -2)
    ev = np.linalg.eigvalsh(mats)  # ascending
    np.testing.assert_allclose(lam1, ev[..., 1], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lam2, ev[..., 0], rtol=1e-5, atol=1e-6)
    assert np.all(lam1 >= lam2)


def test_structure_tensor_of_grey_image() -> None:
    rng = np.random.default_rng(3)
    grey = rs.gaussian_smooth(rng.uniform(0, 255, size=(14, 18)), 2.0)
    rgb = np.repeat(grey[:, :, None], 3, axis=2)
    j11, j12, j22 = rs.color_structure_tensor(rgb, sigma=1.0, contrast=20.0)
    gx, gy = rs.smoothed_gradient(grey, 1.0)
    gx, gy = gx / 20.0, gy / 20.0
    np.testing.assert_allclose(j11, 3 * gx * gx, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(j12, 3 * gx * gy, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(j22, 3 * gy * gy, rtol=1e-4, atol=1e-7)
    lam1, lam2 = rs.tensor_eigenvalues(j11, j12, j22)
    # Rank one: lam1 = trace, lam2 = 0.
    np.testing.assert_allclose(lam1, j11 + j22, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(lam2, 0.0, atol=1e-5)


def _random_rgb(seed: int = 4, shape: tuple[int, int] = (24, 28)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=(*shape, 3)).astype(np.uint8)


def test_color_edge_ordering() -> None:
    rgb = _random_rgb()
    bel = rs.g_rgb(rgb, color_edge="beltrami")
    cum = rs.g_rgb(rgb, color_edge="cumani")
    shi = rs.g_rgb(rgb, color_edge="shi_tomasi")
    for g in (bel, cum, shi):
        assert g.dtype == np.float32 and g.shape == rgb.shape[:2]
        assert np.all((g > 0) & (g <= 1))
    tol = 1e-6
    assert np.all(bel <= cum + tol)
    assert np.all(cum <= shi + tol)
    assert bel.min() < 0.5  # random colour noise is edgy


def test_color_edges_match_tensor_invariants() -> None:
    rgb = _random_rgb(5).astype(np.float64)
    j11, j12, j22 = (t.astype(np.float64) for t in rs.color_structure_tensor(rgb))
    tr = j11 + j22
    det = j11 * j22 - j12**2
    det_e = (1 + j11) * (1 + j22) - j12**2  # det(I + J_C), eqs. 20-23
    bel = rs.g_rgb(rgb, color_edge="beltrami")
    np.testing.assert_allclose(bel, np.exp(-(det_e - 1)), rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(bel, np.exp(-(tr + det)), rtol=1e-4, atol=1e-7)
    for k in (0.04, 0.5):
        har = rs.g_rgb(rgb, color_edge="harris", harris_k=k)
        np.testing.assert_allclose(har, np.exp(-np.abs(det - k * tr**2)), rtol=1e-4, atol=1e-7)


def test_g_rgb_flat_is_one_and_unknown_name_raises() -> None:
    flat = np.full((10, 10, 3), 40, dtype=np.uint8)
    for name in rs.COLOR_EDGES:
        np.testing.assert_allclose(rs.g_rgb(flat, color_edge=name), 1.0)
    with pytest.raises(ValueError):
        rs.g_rgb(flat, color_edge="canny")
    with pytest.raises(ValueError):
        rs.g_rgb(flat[:, :, 0])


def test_edge_indicators_fusions() -> None:
    rgb = _random_rgb(6, (20, 22))
    rng = np.random.default_rng(7)
    ir = rng.uniform(0, 255, size=(20, 22)).astype(np.float32)
    gi, gc, gf = rs.edge_indicators(ir, rgb, fusion="min")
    np.testing.assert_allclose(gi, rs.g_ir(ir))
    np.testing.assert_allclose(gc, rs.g_rgb(rgb))
    np.testing.assert_array_equal(gf, np.minimum(gi, gc))
    np.testing.assert_array_equal(rs.edge_indicators(ir, rgb, fusion="ir")[2], gi)
    np.testing.assert_array_equal(rs.edge_indicators(ir, rgb, fusion="rgb")[2], gc)

    # Tensor fusion: weight 0 gives the colour indicator; IR edges can only lower g.
    for name in rs.COLOR_EDGES:
        g0 = rs.edge_indicators(ir, rgb, fusion="tensor", ir_weight=0.0, color_edge=name)[2]
        np.testing.assert_allclose(g0, rs.g_rgb(rgb, color_edge=name), rtol=1e-6)
    gt = rs.edge_indicators(ir, rgb, fusion="tensor", ir_weight=3.0)[2]
    assert np.all(gt <= gc + 1e-6)
    assert np.any(gt < gc - 1e-3)


def test_edge_indicators_tensor_fusion_grey_equivalence() -> None:
    # Flat colour image: J_T is the weighted IR tensor alone, rank one, so the Beltrami
    # indicator is exp(-w |grad IR / contrast|^2).
    rng = np.random.default_rng(8)
    ir = rs.gaussian_smooth(rng.uniform(0, 255, size=(16, 16)), 1.5)
    rgb = np.full((16, 16, 3), 90.0)
    gf = rs.edge_indicators(ir, rgb, fusion="tensor", ir_weight=2.0, ir_contrast=3.0)[2]
    gx, gy = rs.smoothed_gradient(ir, 1.0)
    expected = np.exp(-2.0 * (gx.astype(np.float64) ** 2 + gy.astype(np.float64) ** 2) / 9.0)
    np.testing.assert_allclose(gf, expected, rtol=1e-4, atol=1e-7)


def test_edge_indicators_without_rgb_and_errors() -> None:
    ir = np.random.default_rng(9).uniform(0, 255, size=(12, 12))
    for fusion in rs.FUSIONS:
        gi, gc, gf = rs.edge_indicators(ir, None, fusion=fusion)
        np.testing.assert_array_equal(gc, 1.0)
        np.testing.assert_array_equal(gf, gi)
        assert gi.dtype == gc.dtype == gf.dtype == np.float32
    with pytest.raises(ValueError):
        rs.edge_indicators(ir, None, fusion="max")
    with pytest.raises(ValueError):
        rs.edge_indicators(ir, np.zeros((12, 13, 3)))


# --------------------------------------------------------------------------------------------
# Signed distance and level set steps
# --------------------------------------------------------------------------------------------


def test_signed_distance_of_a_disk() -> None:
    m = _disk_mask(61, 61, 30, 30, 20)
    phi = rs.signed_distance(m)
    assert phi.dtype == np.float32
    assert np.all((phi < 0) == m)
    yy, xx = _grid(61, 61)
    exact = np.hypot(yy - 30, xx - 30) - 20
    assert np.abs(phi - exact).max() <= 1.0


def test_signed_distance_small_cases() -> None:
    m = np.zeros((5, 7), dtype=bool)
    m[2, 3] = True
    phi = rs.signed_distance(m)
    assert phi[2, 3] == pytest.approx(-0.5)
    assert phi[2, 4] == pytest.approx(0.5)
    assert phi[3, 4] == pytest.approx(np.sqrt(2) - 0.5, rel=1e-6)
    assert phi[0, 0] == pytest.approx(np.hypot(2, 3) - 0.5, rel=1e-6)
    np.testing.assert_array_equal(rs.signed_distance(np.zeros((5, 7), bool)), 12 - 0.5)
    np.testing.assert_array_equal(rs.signed_distance(np.ones((5, 7), bool)), -(12 - 0.5))


def test_levelset_step_fixed_points_and_planar_front() -> None:
    g = np.ones((10, 12))
    const = np.full((10, 12), 3.0)
    np.testing.assert_array_equal(rs.levelset_step(const, g, 1.0, 0.5), const)

    _, xx = _grid(10, 12)
    plane = xx - 5.5  # phi < 0 on the left; |grad phi| = 1, K = 0
    out = rs.levelset_step(plane, g, 1.0, 0.25)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out[:, :-1], plane[:, :-1] + 0.25, atol=1e-6)
    # g = 0 stops propagation entirely (and grad g = 0).
    np.testing.assert_array_equal(rs.levelset_step(plane, np.zeros_like(g), 1.0, 0.25), plane)
    # Negative c moves the front the other way.
    out = rs.levelset_step(plane, g, -1.0, 0.25)
    np.testing.assert_allclose(out[:, 1:], plane[:, 1:] - 0.25, atol=1e-6)
    assert rs.levelset_evolve(plane, g, 1.0, 0.25, 0).dtype == np.float32
    np.testing.assert_array_equal(rs.levelset_evolve(plane, g, 1.0, 0.25, 0), plane)


def test_levelset_step_advection_is_upwinded() -> None:
    # phi = x (K = 0), g = 1 + 0.1 x^2 / 100 along x; c = 0 leaves only g K|..| + grad g . grad.
    _, xx = _grid(6, 20)
    phi = xx.copy()
    g = 0.5 + 0.01 * (xx - 10.0) ** 2
    out = rs.levelset_step(phi, g, 0.0, 1.0)
    gx = np.zeros_like(g)
    gx[:, 1:-1] = (g[:, 2:] - g[:, :-2]) / 2
    # Dmx = Dpx = 1 in the interior, so adv = gx there.
    np.testing.assert_allclose(out[:, 1:-1] - phi[:, 1:-1], gx[:, 1:-1], atol=1e-5)


def test_levelset_shrinks_a_large_circle() -> None:
    n, r0_mask, steps, dt, c = 120, 40.0, 40, 0.25, 1.0
    phi = rs.signed_distance(_disk_mask(n, n, 60, 60, r0_mask))
    r0 = _radius_from_area(phi)
    out = rs.levelset_evolve(phi, np.ones((n, n)), c, dt, steps)
    r1 = _radius_from_area(out)
    # dr/dt = -(c + 1/r): integrate the curvature term along the way.
    r = r0
    for _ in range(steps):
        r -= dt * (c + 1.0 / r)
    assert r0 - r1 == pytest.approx(r0 - r, abs=1.0)
    assert r0 - r1 > c * dt * steps - 1.0


def test_levelset_step_matches_hand_calculation_at_one_pixel() -> None:
    rng = np.random.default_rng(10)
    phi = rng.normal(size=(5, 5))
    g = rng.uniform(0.2, 1.0, size=(5, 5))
    c, dt = 0.7, 0.3
    y, x = 2, 2
    p = phi
    dmx, dpx = p[y, x] - p[y, x - 1], p[y, x + 1] - p[y, x]
    dmy, dpy = p[y, x] - p[y - 1, x], p[y + 1, x] - p[y, x]
    f = -g[y, x] * c
    if f > 0:
        grad = np.sqrt(max(dmx, 0) ** 2 + min(dpx, 0) ** 2 + max(dmy, 0) ** 2 + min(dpy, 0) ** 2)
        prop = -f * grad
    else:
        grad = np.sqrt(min(dmx, 0) ** 2 + max(dpx, 0) ** 2 + min(dmy, 0) ** 2 + max(dpy, 0) ** 2)
        prop = -f * grad
    phx = (p[y, x + 1] - p[y, x - 1]) / 2
    phy = (p[y + 1, x] - p[y - 1, x]) / 2
    phxx = p[y, x + 1] - 2 * p[y, x] + p[y, x - 1]
    phyy = p[y + 1, x] - 2 * p[y, x] + p[y - 1, x]
    phxy = (p[y + 1, x + 1] - p[y + 1, x - 1] - p[y - 1, x + 1] + p[y - 1, x - 1]) / 4
    k = (phxx * phy**2 - 2 * phx * phy * phxy + phyy * phx**2) / (phx**2 + phy**2 + 1e-6) ** 1.5
    k = min(max(k, -1.0), 1.0)
    curv = g[y, x] * k * np.hypot(phx, phy)
    gx = (g[y, x + 1] - g[y, x - 1]) / 2
    gy = (g[y + 1, x] - g[y - 1, x]) / 2
    adv = gx * (dmx if gx < 0 else dpx) + gy * (dmy if gy < 0 else dpy)
    expected = p[y, x] + dt * (prop + curv + adv)
    out = rs.levelset_step(phi, g, c, dt)
    assert out[y, x] == pytest.approx(expected, rel=1e-5, abs=1e-6)


def _ring_g(n: int, ring: float, depth: float = 0.95, width: float = 2.0) -> np.ndarray:
    """Edge indicator with a Gaussian valley of low g on a circle of radius `ring`."""
    yy, xx = _grid(n, n)
    rad = np.hypot(yy - n / 2, xx - n / 2)
    return 1.0 - depth * np.exp(-((rad - ring) ** 2) / (2 * width**2))


def _circle_phi(n: int, r: float) -> np.ndarray:
    yy, xx = _grid(n, n)
    return rs.signed_distance(np.hypot(yy - n / 2, xx - n / 2) <= r)


@pytest.mark.parametrize("r0", [15.0, 21.0])
def test_advection_pulls_contour_onto_ring_edge(r0: float) -> None:
    # c = 0: only curvature (which can only shrink a circle) and grad g . grad phi act. A
    # contour started inside the ring grows onto it, one started outside shrinks onto it.
    n, ring = 80, 18.0
    out = rs.levelset_evolve(_circle_phi(n, r0), _ring_g(n, ring), 0.0, 0.25, 200)
    assert abs(_radius_from_area(out) - ring) < 1.0


def test_balloon_contour_stops_on_ring_edge() -> None:
    # c = 1 from radius 32: the contour reaches the ring (g >= 0.05 there, so propagation
    # alone would not stop it) and the advection term holds it there.
    # Without reinitialisation the level sets piling up outside the ring steepen phi until the
    # per-term upwinding lets it creep inwards again (after about 120 steps here), so the test
    # looks at a window just after arrival.
    n, ring = 80, 18.0
    g = _ring_g(n, ring)
    phi = rs.levelset_evolve(_circle_phi(n, 32.0), g, 1.0, 0.25, 70)
    radii = []
    for _ in range(3):
        phi = rs.levelset_evolve(phi, g, 1.0, 0.25, 10)
        radii.append(_radius_from_area(phi))
    assert all(abs(r - ring) < 1.0 for r in radii)
    assert max(radii) - min(radii) < 0.5


def test_levelset_contour_stops_at_ir_object_edge() -> None:
    # End to end: a bright IR disk (radius 12) inside an initial contour of radius 25.
    n = 64
    yy, xx = _grid(n, n)
    rad = np.hypot(yy - 32, xx - 32)
    ir = np.where(rad <= 12, 160.0, 40.0)
    g = rs.edge_indicators(ir)[2]
    out = rs.levelset_evolve(rs.signed_distance(rad <= 25), g, 1.0, 0.25, 200)
    inside = out < 0
    assert abs(_radius_from_area(out) - 12.0) < 1.5
    assert np.all(inside[rad <= 10])
    assert not np.any(inside[rad >= 15])


# --------------------------------------------------------------------------------------------
# Shape-based split (Algorithm 2)
# --------------------------------------------------------------------------------------------


def test_disk_structuring_element() -> None:
    d = rs.disk(2)
    assert d.shape == (5, 5) and d.dtype == bool
    assert d.sum() == 13
    assert d[0, 2] and d[1, 1] and not d[0, 1]
    assert rs.disk(0).sum() == 1
    with pytest.raises(ValueError):
        rs.disk(-1)


@pytest.mark.parametrize("gap", [5, 9, 12, 15])
@pytest.mark.parametrize("width", [1, 3, 5])
def test_shape_split_two_disks_joined_by_a_bridge(gap: int, width: int) -> None:
    # Algorithm 2 alone: the upright-parts check (our addition) would keep two disks whole.
    m = _two_disks(gap, width)
    lab = rs.shape_split(m, min_part_aspect=0.0)
    assert lab.dtype == np.int32 and lab.shape == m.shape
    assert lab.max() == 2
    assert np.all(lab[~m] == 0)
    sep = m & (lab == 0)
    # The bridge is cut (a thin line across it) and nothing else is removed.
    assert 1 <= sep.sum() <= 2 * width
    cy, mid = m.shape[0] // 2, m.shape[1] // 2
    half = (2 * 14 + gap) / 2.0
    left = lab[cy, int(mid - half)]
    right = lab[cy, int(np.ceil(mid + half))]
    assert {left, right} == {1, 2}
    # Each part is one of the disks plus its half of the bridge.
    _, xx = _grid(*m.shape)
    assert np.all(lab[m & (xx < mid - 2)] == left)
    assert np.all(lab[m & (xx > mid + 2)] == right)


def test_shape_split_keeps_an_ellipse() -> None:
    yy, xx = _grid(60, 80)
    m = ((yy - 30) / 12.0) ** 2 + ((xx - 40) / 30.0) ** 2 <= 1.0
    lab = rs.shape_split(m)
    assert lab.dtype == np.int32
    np.testing.assert_array_equal(lab, m.astype(np.int32))


def test_shape_split_keeps_a_disk_with_a_tiny_bump() -> None:
    m = _disk_mask(50, 50, 25, 25, 15)
    m[23:27, 40:44] = True  # 4x4 bump on the rim: gone after erosion by a radius 3 disk
    np.testing.assert_array_equal(rs.shape_split(m), m.astype(np.int32))


def test_shape_split_rejects_a_small_part() -> None:
    # A 9x9 knob on a thin neck survives erosion as a second marker, but the part it yields
    # (< 60 px) fails ValidateSplit, so the region is kept whole.
    m = _disk_mask(50, 70, 25, 25, 15)
    m[24:27, 40:50] = True
    m[21:30, 50:59] = True
    assert rs.shape_split(m, min_part_area=1, min_part_fraction=0.0, min_part_aspect=0.0).max() == 2
    np.testing.assert_array_equal(rs.shape_split(m), m.astype(np.int32))


def test_shape_split_validation_thresholds() -> None:
    m = _two_disks(9, 3)
    area = m.sum()
    paper = {"min_part_aspect": 0.0}
    assert rs.shape_split(m, min_part_fraction=0.51, **paper).max() == 1
    assert rs.shape_split(m, min_part_area=area, **paper).max() == 1
    lab = rs.shape_split(m, **paper)
    sep = int(np.count_nonzero(m & (lab == 0)))
    assert lab.max() == 2 and sep > 0
    assert rs.shape_split(m, max_separator_fraction=sep / area, **paper).max() == 2
    assert rs.shape_split(m, max_separator_fraction=(sep - 0.5) / area, **paper).max() == 1


def test_shape_split_keeps_the_pieces_of_a_vehicle_whole() -> None:
    # Two 24 x 28 blocks (a van's cab and body) joined by a narrow neck: Algorithm 2 cuts
    # them apart, but neither piece is upright as a person is, so the region is kept; two
    # upright 12 x 36 bodies joined the same way are still cut.
    yy, xx = _grid(60, 80)
    neck = (np.abs(yy - 30) <= 1) & (xx >= 30) & (xx < 36)
    van = ((yy >= 16) & (yy < 44) & (((xx >= 6) & (xx < 30)) | ((xx >= 36) & (xx < 60)))) | neck
    assert rs.shape_split(van, min_part_aspect=0.0).max() == 2
    np.testing.assert_array_equal(rs.shape_split(van), van.astype(np.int32))
    pair = ((yy >= 12) & (yy < 48) & (((xx >= 18) & (xx < 30)) | ((xx >= 36) & (xx < 48)))) | neck
    assert rs.shape_split(pair).max() == 2


def test_shape_split_empty_and_single_marker() -> None:
    empty = np.zeros((10, 10), dtype=bool)
    out = rs.shape_split(empty)
    assert out.dtype == np.int32
    np.testing.assert_array_equal(out, 0)
    # Too thin to survive erosion at all: no markers, kept whole.
    line = np.zeros((10, 20), dtype=bool)
    line[5, 2:18] = True
    np.testing.assert_array_equal(rs.shape_split(line), line.astype(np.int32))
