"""Plain NumPy/SciPy reference for edge indicators, geodesic active contours and shape splitting.

Written directly from Bunyak et al. 2007, "Flux Tensor Constrained Geodesic Active Contours
with Sensor Fusion for Persistent Object Tracking" (J. Multimedia 2(4)):

* Section IV, eqs. 17-27: the infrared edge indicator ``g_IR``, the 2-D colour structure
  tensor ``J_C`` and its eigenvalues, the Beltrami / Cumani / Shi-Tomasi / Harris colour edge
  indicators ``g_RGB`` and their fusion ``g_F`` (min fusion, eq. 27, or IR as a weighted fourth
  tensor channel);
* Section III-A, eqs. 14-16: one explicit, upwinded time step of the geodesic active contour
  level set equation
  ``d(phi)/dt = g (c + K) |grad phi| + grad g . grad phi`` with ``phi < 0`` inside;
* Section V, Algorithm 2, eq. 28: shape-based splitting of a region by erosion markers and
  competitive conditional dilation.

It follows a fixed discretisation (stated in each docstring) so that a fast implementation can
be compared against it to about 1e-5. Everything is computed in float64 and returned as float32
(bool / int32 for masks and labels). Images are indexed ``[y, x]`` (row, column); ``x`` is the
column axis. Every finite difference replicates the edge pixel at the borders.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "COLOR_EDGES",
    "FUSIONS",
    "color_structure_tensor",
    "disk",
    "edge_indicators",
    "g_ir",
    "g_rgb",
    "gaussian_kernel",
    "gaussian_smooth",
    "levelset_evolve",
    "levelset_step",
    "shape_split",
    "signed_distance",
    "smoothed_gradient",
    "tensor_eigenvalues",
]

COLOR_EDGES: tuple[str, ...] = ("beltrami", "cumani", "shi_tomasi", "harris")
"""Names accepted by ``color_edge``."""

FUSIONS: tuple[str, ...] = ("min", "ir", "rgb", "tensor")
"""Names accepted by ``fusion``."""

_CURVATURE_EPS = 1e-6
_STRUCT8 = np.ones((3, 3), dtype=bool)


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------


def _as_image(img: np.ndarray, name: str = "img") -> np.ndarray:
    a = np.asarray(img, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"{name} must be 2-D (M, N), got shape {a.shape}")
    return a


def _as_rgb(rgb: np.ndarray) -> np.ndarray:
    a = np.asarray(rgb, dtype=np.float64)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError(f"rgb must have shape (M, N, 3), got {a.shape}")
    return a


def _check_positive(value: float, name: str) -> None:
    if not (value > 0.0 and math.isfinite(value)):
        raise ValueError(f"{name} must be a positive finite number, got {value}")


def gaussian_kernel(sigma: float) -> np.ndarray:
    """Return the sampled, normalised 1-D Gaussian used by :func:`gaussian_smooth`.

    Parameters
    ----------
    sigma : float
        Standard deviation in pixels, ``> 0``.

    Returns
    -------
    numpy.ndarray
        Shape (2 r + 1,), float64, ``w[k] ~ exp(-k^2 / (2 sigma^2))`` for ``k = -r .. r`` with
        ``r = ceil(3 sigma)``, summing to 1.
    """
    _check_positive(float(sigma), "sigma")
    r = math.ceil(3.0 * sigma)
    k = np.arange(-r, r + 1, dtype=np.float64)
    w = np.exp(-(k**2) / (2.0 * sigma * sigma))
    return w / w.sum()


def disk(radius: int) -> np.ndarray:
    """Return the disk structuring element of integer radius `radius`.

    Parameters
    ----------
    radius : int
        Radius ``r >= 0``.

    Returns
    -------
    numpy.ndarray
        Shape (2 r + 1, 2 r + 1), bool; true at offsets ``(dy, dx)`` with
        ``dy^2 + dx^2 <= r^2``.
    """
    r = int(radius)
    if r < 0 or r != radius:
        raise ValueError(f"radius must be a non-negative integer, got {radius}")
    d = np.arange(-r, r + 1)
    return (d[:, None] ** 2 + d[None, :] ** 2) <= r * r


def _smooth64(a: np.ndarray, sigma: float) -> np.ndarray:
    from scipy import ndimage

    sigma = float(sigma)
    if sigma == 0.0:
        return a.copy()
    w = gaussian_kernel(sigma)
    out = ndimage.correlate1d(a, w, axis=1, mode="nearest")
    return ndimage.correlate1d(out, w, axis=0, mode="nearest")


def _central(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Central differences (d/dx, d/dy) of a 2-D float64 array, edge-replicated."""
    p = np.pad(a, 1, mode="edge")
    dx = (p[1:-1, 2:] - p[1:-1, :-2]) / 2.0
    dy = (p[2:, 1:-1] - p[:-2, 1:-1]) / 2.0
    return dx, dy


def _gradient64(a: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    return _central(_smooth64(a, sigma))


def _tensor64(rgb: np.ndarray, sigma: float, contrast: float) -> tuple[np.ndarray, ...]:
    j11 = np.zeros(rgb.shape[:2])
    j12 = np.zeros(rgb.shape[:2])
    j22 = np.zeros(rgb.shape[:2])
    for c in range(rgb.shape[2]):
        gx, gy = _gradient64(rgb[:, :, c], sigma)
        gx /= contrast
        gy /= contrast
        j11 += gx * gx
        j12 += gx * gy
        j22 += gy * gy
    return j11, j12, j22


def _eigen64(j11: np.ndarray, j12: np.ndarray, j22: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    half_trace = 0.5 * (j11 + j22)
    root = 0.5 * np.sqrt((j11 - j22) ** 2 + (2.0 * j12) ** 2)
    return half_trace + root, half_trace - root


def _edge_function(
    lam1: np.ndarray, lam2: np.ndarray, color_edge: str, harris_k: float
) -> np.ndarray:
    if color_edge == "beltrami":
        return np.exp(-(lam1 + lam2 + lam1 * lam2))
    if color_edge == "cumani":
        return np.exp(-lam1)
    if color_edge == "shi_tomasi":
        return np.exp(-lam2)
    if color_edge == "harris":
        return np.exp(-np.abs(lam1 * lam2 - harris_k * (lam1 + lam2) ** 2))
    raise ValueError(f"unknown color_edge {color_edge!r}; expected one of {COLOR_EDGES}")


# --------------------------------------------------------------------------------------------
# Section IV: edge indicator functions
# --------------------------------------------------------------------------------------------


def gaussian_smooth(img: np.ndarray, sigma: float) -> np.ndarray:
    """Smooth an image with a separable, truncated, sampled Gaussian.

    Parameters
    ----------
    img : numpy.ndarray
        Shape (M, N); uint8, uint16, float32 or float64.
    sigma : float
        Standard deviation in pixels, ``>= 0``. ``0`` returns the image unchanged (as float).

    Returns
    -------
    numpy.ndarray
        Shape (M, N), float32. Correlation along rows then columns with
        :func:`gaussian_kernel`, replicating the edge pixel at the borders (``mode='nearest'``).
    """
    a = _as_image(img)
    if float(sigma) != 0.0:
        _check_positive(float(sigma), "sigma")
    return _smooth64(a, sigma).astype(np.float32)


def smoothed_gradient(img: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Central-difference gradient of the Gaussian-smoothed image.

    Parameters
    ----------
    img : numpy.ndarray
        Shape (M, N).
    sigma : float
        Smoothing scale, ``>= 0`` (see :func:`gaussian_smooth`).

    Returns
    -------
    gx, gy : numpy.ndarray
        Shape (M, N), float32. With ``S = gaussian_smooth(img, sigma)`` padded by one replicated
        pixel: ``gx[y, x] = (S[y, x+1] - S[y, x-1]) / 2`` and
        ``gy[y, x] = (S[y+1, x] - S[y-1, x]) / 2``.
    """
    a = _as_image(img)
    if float(sigma) != 0.0:
        _check_positive(float(sigma), "sigma")
    gx, gy = _gradient64(a, sigma)
    return gx.astype(np.float32), gy.astype(np.float32)


def g_ir(ir: np.ndarray, sigma: float = 1.0, contrast: float = 2.5) -> np.ndarray:
    """Infrared edge indicator, eq. 17, with a contrast scale.

    Parameters
    ----------
    ir : numpy.ndarray
        Infrared image, shape (M, N).
    sigma : float
        Gaussian smoothing scale in pixels.
    contrast : float
        Gradient magnitude (input units per pixel) at which ``g`` falls to ``1/e``; ``> 0``.

    Returns
    -------
    numpy.ndarray
        Shape (M, N), float32 in (0, 1]: ``exp(-sqrt(gx^2 + gy^2) / contrast)`` with
        ``(gx, gy) = smoothed_gradient(ir, sigma)``.
    """
    _check_positive(float(contrast), "contrast")
    a = _as_image(ir, "ir")
    gx, gy = _gradient64(a, sigma)
    return np.exp(-np.hypot(gx, gy) / contrast).astype(np.float32)


def color_structure_tensor(
    rgb: np.ndarray, sigma: float = 1.0, contrast: float = 25.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """2-D colour structure tensor ``J_C``, eq. 18 (no neighbourhood integration).

    Parameters
    ----------
    rgb : numpy.ndarray
        Colour image, shape (M, N, 3).
    sigma : float
        Gaussian smoothing scale of each channel before differentiation.
    contrast : float
        Each channel gradient is divided by `contrast` (``> 0``) before forming products.

    Returns
    -------
    j11, j12, j22 : numpy.ndarray
        Shape (M, N), float32: ``sum_c gx_c^2``, ``sum_c gx_c gy_c``, ``sum_c gy_c^2`` with
        ``(gx_c, gy_c) = smoothed_gradient(rgb[:, :, c], sigma) / contrast``.
    """
    _check_positive(float(contrast), "contrast")
    j = _tensor64(_as_rgb(rgb), sigma, float(contrast))
    return tuple(t.astype(np.float32) for t in j)  # type: ignore[return-value]


def tensor_eigenvalues(
    j11: np.ndarray, j12: np.ndarray, j22: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of the symmetric 2x2 tensor field, eq. 19.

    Parameters
    ----------
    j11, j12, j22 : numpy.ndarray
        Tensor components, shape (M, N) (any common shape works).

    Returns
    -------
    lam1, lam2 : numpy.ndarray
        Float32, same shape; ``lam1,2 = ((j11 + j22) +- sqrt((j11 - j22)^2 + (2 j12)^2)) / 2``,
        so ``lam1 >= lam2``.
    """
    a = np.asarray(j11, dtype=np.float64)
    b = np.asarray(j12, dtype=np.float64)
    d = np.asarray(j22, dtype=np.float64)
    lam1, lam2 = _eigen64(a, b, d)
    return lam1.astype(np.float32), lam2.astype(np.float32)


def g_rgb(
    rgb: np.ndarray,
    sigma: float = 1.0,
    contrast: float = 25.0,
    color_edge: str = "beltrami",
    harris_k: float = 0.5,
) -> np.ndarray:
    """Colour edge indicator from the structure tensor eigenvalues, eqs. 20-26.

    Parameters
    ----------
    rgb : numpy.ndarray
        Colour image, shape (M, N, 3).
    sigma, contrast : float
        As in :func:`color_structure_tensor`.
    color_edge : {"beltrami", "cumani", "shi_tomasi", "harris"}
        ``"beltrami"``: ``exp(-(det(I + J_C) - 1)) = exp(-(lam1 + lam2 + lam1 lam2))``
        (eqs. 20-23, shifted so that ``g = 1`` on flat colour); ``"cumani"``: ``exp(-lam1)``
        (eq. 26); ``"shi_tomasi"``: ``exp(-lam2)`` (eq. 25); ``"harris"``:
        ``exp(-|lam1 lam2 - k (lam1 + lam2)^2|)`` (eq. 24).
    harris_k : float
        The Harris ``k``.

    Returns
    -------
    numpy.ndarray
        Shape (M, N), float32 in (0, 1].

    Raises
    ------
    ValueError
        On an unknown `color_edge`.
    """
    if color_edge not in COLOR_EDGES:
        raise ValueError(f"unknown color_edge {color_edge!r}; expected one of {COLOR_EDGES}")
    _check_positive(float(contrast), "contrast")
    lam1, lam2 = _eigen64(*_tensor64(_as_rgb(rgb), sigma, float(contrast)))
    return _edge_function(lam1, lam2, color_edge, float(harris_k)).astype(np.float32)


def edge_indicators(
    ir: np.ndarray,
    rgb: np.ndarray | None = None,
    sigma: float = 1.0,
    ir_contrast: float = 2.5,
    rgb_contrast: float = 25.0,
    color_edge: str = "beltrami",
    harris_k: float = 0.5,
    fusion: str = "min",
    ir_weight: float = 3.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Infrared, colour and fused edge indicators, eqs. 17-27.

    Parameters
    ----------
    ir : numpy.ndarray
        Infrared image, shape (M, N).
    rgb : numpy.ndarray or None
        Colour image, shape (M, N, 3), or None for infrared only.
    sigma : float
        Gaussian smoothing scale shared by both modalities.
    ir_contrast, rgb_contrast : float
        Contrast scales of :func:`g_ir` and :func:`g_rgb`.
    color_edge, harris_k
        As in :func:`g_rgb`; also used by ``fusion="tensor"``.
    fusion : {"min", "ir", "rgb", "tensor"}
        ``"min"``: ``g_F = min(g_IR, g_RGB)`` (eq. 27); ``"ir"``: ``g_F = g_IR``; ``"rgb"``:
        ``g_F = g_RGB``; ``"tensor"``: IR is a weighted fourth tensor channel,
        ``J_T = J_C + ir_weight * (grad IR / ir_contrast)(grad IR / ir_contrast)^T`` and
        ``g_F`` is the `color_edge` function of ``J_T``'s eigenvalues.
    ir_weight : float
        Weight of the IR channel in ``J_T``.

    Returns
    -------
    g_ir, g_rgb, g_f : numpy.ndarray
        Shape (M, N), float32. With ``rgb=None``, ``g_rgb`` is all ones and ``g_f = g_ir``
        whatever `fusion`.

    Raises
    ------
    ValueError
        On an unknown `fusion` or `color_edge`, or mismatched shapes.
    """
    if fusion not in FUSIONS:
        raise ValueError(f"unknown fusion {fusion!r}; expected one of {FUSIONS}")
    if color_edge not in COLOR_EDGES:
        raise ValueError(f"unknown color_edge {color_edge!r}; expected one of {COLOR_EDGES}")
    _check_positive(float(ir_contrast), "ir_contrast")
    _check_positive(float(rgb_contrast), "rgb_contrast")
    a = _as_image(ir, "ir")
    igx, igy = _gradient64(a, sigma)
    gi = np.exp(-np.hypot(igx, igy) / ir_contrast)
    if rgb is None:
        gi32 = gi.astype(np.float32)
        return gi32, np.ones_like(gi32), gi32.copy()
    c = _as_rgb(rgb)
    if c.shape[:2] != a.shape:
        raise ValueError(f"rgb shape {c.shape} does not match ir shape {a.shape}")
    j11, j12, j22 = _tensor64(c, sigma, float(rgb_contrast))
    gc = _edge_function(*_eigen64(j11, j12, j22), color_edge, float(harris_k))
    if fusion == "min":
        gf = np.minimum(gi, gc)
    elif fusion == "ir":
        gf = gi
    elif fusion == "rgb":
        gf = gc
    else:
        ux = igx / ir_contrast
        uy = igy / ir_contrast
        w = float(ir_weight)
        lam1, lam2 = _eigen64(j11 + w * ux * ux, j12 + w * ux * uy, j22 + w * uy * uy)
        gf = _edge_function(lam1, lam2, color_edge, float(harris_k))
    return gi.astype(np.float32), gc.astype(np.float32), gf.astype(np.float32)


# --------------------------------------------------------------------------------------------
# Section III-A: level set geodesic active contour
# --------------------------------------------------------------------------------------------


def signed_distance(mask: np.ndarray) -> np.ndarray:
    """Signed distance to a mask's boundary, negative inside.

    Parameters
    ----------
    mask : numpy.ndarray
        Shape (M, N), bool (non-zero counts as inside).

    Returns
    -------
    numpy.ndarray
        Shape (M, N), float32. Outside: (Euclidean distance from the pixel centre to the nearest
        mask pixel centre) ``- 0.5``; inside: ``-``((distance to the nearest non-mask pixel
        centre) ``- 0.5``). When the set measured to is empty (empty or full mask) that
        distance is ``M + N``.
    """
    from scipy import ndimage

    m = np.asarray(mask).astype(bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be 2-D (M, N), got shape {m.shape}")
    big = float(m.shape[0] + m.shape[1])
    if m.any():
        d_out = ndimage.distance_transform_edt(~m)
    else:
        d_out = np.full(m.shape, big)
    if (~m).any():
        d_in = ndimage.distance_transform_edt(m)
    else:
        d_in = np.full(m.shape, big)
    phi = np.where(m, -(d_in - 0.5), d_out - 0.5)
    return phi.astype(np.float32)


def levelset_step(phi: np.ndarray, g: np.ndarray, c: float, dt: float) -> np.ndarray:
    """One explicit time step of the geodesic active contour, eq. 15.

    ``d(phi)/dt = g (c + K) |grad phi| + grad g . grad phi``, with ``phi < 0`` inside, so
    ``c > 0`` shrinks the contour. Every difference replicates the edge (``phi`` and ``g`` are
    padded by one pixel with ``mode='edge'``).

    * Propagation ``g c |grad phi|``: Osher-Sethian upwinding of ``phi_t + F |grad phi| = 0``
      with ``F = -g c``, using the one-sided differences ``Dmx = phi[x] - phi[x-1]``,
      ``Dpx = phi[x+1] - phi[x]`` (and ``Dmy``, ``Dpy`` along rows):
      ``prop = -(max(F, 0) grad_plus + min(F, 0) grad_minus)``.
    * Curvature ``g K |grad phi|``: central differences, ``K`` from eq. 16 with ``1e-6`` added
      to ``phx^2 + phy^2`` in the denominator, clipped to [-1, 1];
      ``curv = g K sqrt(phx^2 + phy^2)``.
    * Advection ``grad g . grad phi``: central ``(gx, gy)``, upwinded as
      ``phi_t + V . grad phi = 0`` with ``V = -grad g``:
      ``adv = gx (Dmx if gx < 0 else Dpx) + gy (Dmy if gy < 0 else Dpy)``.

    Parameters
    ----------
    phi : numpy.ndarray
        Level set function, shape (M, N).
    g : numpy.ndarray
        Edge indicator, shape (M, N).
    c : float
        Constant (balloon) speed.
    dt : float
        Time step.

    Returns
    -------
    numpy.ndarray
        Shape (M, N), float32: ``phi + dt (prop + curv + adv)``.
    """
    p = _as_image(phi, "phi")
    gg = _as_image(g, "g")
    if gg.shape != p.shape:
        raise ValueError(f"g shape {gg.shape} does not match phi shape {p.shape}")
    return _step64(p, gg, float(c), float(dt)).astype(np.float32)


def _step64(p: np.ndarray, gg: np.ndarray, c: float, dt: float) -> np.ndarray:
    pp = np.pad(p, 1, mode="edge")
    centre = pp[1:-1, 1:-1]
    left = pp[1:-1, :-2]
    right = pp[1:-1, 2:]
    up = pp[:-2, 1:-1]
    down = pp[2:, 1:-1]

    dmx = centre - left
    dpx = right - centre
    dmy = centre - up
    dpy = down - centre

    # Propagation: phi_t + F |grad phi| = 0 with F = -g c.
    f = -gg * c
    grad_plus = np.sqrt(
        np.maximum(dmx, 0.0) ** 2
        + np.minimum(dpx, 0.0) ** 2
        + np.maximum(dmy, 0.0) ** 2
        + np.minimum(dpy, 0.0) ** 2
    )
    grad_minus = np.sqrt(
        np.minimum(dmx, 0.0) ** 2
        + np.maximum(dpx, 0.0) ** 2
        + np.minimum(dmy, 0.0) ** 2
        + np.maximum(dpy, 0.0) ** 2
    )
    prop = -(np.maximum(f, 0.0) * grad_plus + np.minimum(f, 0.0) * grad_minus)

    # Curvature, eq. 16, central differences.
    phx = (right - left) / 2.0
    phy = (down - up) / 2.0
    phxx = right - 2.0 * centre + left
    phyy = down - 2.0 * centre + up
    phxy = (pp[2:, 2:] - pp[2:, :-2] - pp[:-2, 2:] + pp[:-2, :-2]) / 4.0
    grad2 = phx * phx + phy * phy
    k = (phxx * phy * phy - 2.0 * phx * phy * phxy + phyy * phx * phx) / (
        grad2 + _CURVATURE_EPS
    ) ** 1.5
    k = np.clip(k, -1.0, 1.0)
    curv = gg * k * np.sqrt(grad2)

    # Advection grad g . grad phi, upwinded against V = -grad g.
    gx, gy = _central(gg)
    adv = gx * np.where(gx < 0.0, dmx, dpx) + gy * np.where(gy < 0.0, dmy, dpy)

    return p + dt * (prop + curv + adv)


def levelset_evolve(phi: np.ndarray, g: np.ndarray, c: float, dt: float, n_iter: int) -> np.ndarray:
    """Apply :func:`levelset_step` `n_iter` times (no reinitialisation).

    Parameters
    ----------
    phi : numpy.ndarray
        Initial level set function, shape (M, N).
    g : numpy.ndarray
        Edge indicator, shape (M, N).
    c, dt : float
        As in :func:`levelset_step`.
    n_iter : int
        Number of steps, ``>= 0``.

    Returns
    -------
    numpy.ndarray
        Shape (M, N), float32; ``phi`` is rounded to float32 after every step, exactly as
        repeated calls of :func:`levelset_step` give.
    """
    if n_iter < 0:
        raise ValueError(f"n_iter must be >= 0, got {n_iter}")
    out = _as_image(phi, "phi").astype(np.float32)
    for _ in range(int(n_iter)):
        out = levelset_step(out, g, c, dt)
    return out


# --------------------------------------------------------------------------------------------
# Section V: shape-based segmentation refinement (Algorithm 2, eq. 28)
# --------------------------------------------------------------------------------------------


def shape_split(
    region: np.ndarray,
    se1_radius: int = 3,
    se2_radius: int = 2,
    min_part_area: int = 60,
    min_part_fraction: float = 0.15,
    max_separator_fraction: float = 0.25,
    max_column_overlap: float = 0.5,
    min_part_aspect: float = 1.5,
) -> np.ndarray:
    """Split one region at narrow necks by erosion markers and competitive dilation.

    Algorithm 2: ``RE = R (-) se1``; the 8-connected components of ``RE`` are markers
    ``1..n`` (raster order of their first pixel). With ``n <= 1`` the region is kept. Otherwise
    the markers grow by repeated conditional dilation (eq. 28): each round, for every marker
    ``i``, ``reach_i = dilate(owner == i, se2) & R & (owner == 0) & ~separator``; a pixel in
    exactly one ``reach_i`` becomes owned by ``i``, a pixel in two or more becomes a separator;
    rounds repeat until one changes nothing. Then a pixel owned by marker ``i`` with an
    8-neighbour owned by a marker ``j < i`` also becomes a separator (territories whose
    fronts met between rounds). The parts are the 8-connected components of
    ``R & ~separator`` (raster order). The split is accepted when there are at least 2 parts,
    each part has ``area >= min_part_area`` and ``>= min_part_fraction * area(R)``, and the
    separator area is ``<= max_separator_fraction * area(R)``.

    Parameters
    ----------
    region : numpy.ndarray
        Shape (M, N), bool; one 8-connected region (non-zero counts as inside).
    se1_radius : int
        Radius of the erosion disk (see :func:`disk`); pixels outside the array are
        background.
    se2_radius : int
        Radius of the dilation disk.
    min_part_area : int
        Smallest accepted part, in pixels.
    min_part_fraction : float
        Smallest accepted part as a fraction of the region's area.
    max_separator_fraction : float
        Largest accepted separator area as a fraction of the region's area.
    max_column_overlap : float
        Upright shape model: the largest overlap of two parts' column ranges, as a fraction
        of the narrower part's width (1 disables the check).
    min_part_aspect : float
        Upright parts: every part's row range is at least this many times its column
        range, as standing people are and the pieces of a cut vehicle are not (0 disables
        the check).

    Returns
    -------
    numpy.ndarray
        Shape (M, N), int32. Accepted split: part labels ``1..n_parts``, 0 on separators and
        outside. Otherwise the region as label 1. An empty region gives all zeros.
    """
    from scipy import ndimage

    r = np.asarray(region).astype(bool)
    if r.ndim != 2:
        raise ValueError(f"region must be 2-D (M, N), got shape {r.shape}")
    area = int(r.sum())
    if area == 0:
        return np.zeros(r.shape, dtype=np.int32)
    kept = r.astype(np.int32)

    eroded = ndimage.binary_erosion(r, structure=disk(se1_radius), border_value=0)
    markers, n = ndimage.label(eroded, structure=_STRUCT8)
    if n <= 1:
        return kept

    se2 = disk(se2_radius)
    owner = markers.astype(np.int32)
    separator = np.zeros(r.shape, dtype=bool)
    while True:
        free = r & (owner == 0) & ~separator
        count = np.zeros(r.shape, dtype=np.int32)
        claim = np.zeros(r.shape, dtype=np.int32)
        for i in range(1, n + 1):
            reach = ndimage.binary_dilation(owner == i, structure=se2) & free
            count += reach
            claim[reach] = i
        if not count.any():
            break
        single = count == 1
        owner[single] = claim[single]
        separator |= count >= 2

    # Fronts that meet an even number of pixels apart never claim a pixel in the same round;
    # their territories touch without a separator. Cut there too: a pixel of marker i with
    # an 8-neighbour owned by a marker j < i becomes a separator.
    padded = np.pad(owner, 1, constant_values=0)
    mine = owner > 0
    touch = np.zeros(r.shape, dtype=bool)
    rows, cols = r.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            nb = padded[1 + dy : 1 + dy + rows, 1 + dx : 1 + dx + cols]
            touch |= mine & (nb > 0) & (nb < owner)
    separator |= touch

    parts, n_parts = ndimage.label(r & ~separator, structure=_STRUCT8)
    if n_parts < 2:
        return kept
    sizes = np.bincount(parts.ravel(), minlength=n_parts + 1)[1:]
    if sizes.min() < min_part_area or sizes.min() < min_part_fraction * area:
        return kept
    if int(separator.sum()) > max_separator_fraction * area:
        return kept
    # Upright shape model: the parts must stand side by side; any two parts' column ranges
    # overlap by at most max_column_overlap of the narrower one's width.
    cols = []
    for i in range(1, n_parts + 1):
        xs = np.nonzero((parts == i).any(axis=0))[0]
        cols.append((int(xs.min()), int(xs.max()) + 1))
    for a in range(n_parts):
        for b in range(a + 1, n_parts):
            overlap = max(0, min(cols[a][1], cols[b][1]) - max(cols[a][0], cols[b][0]))
            narrower = min(cols[a][1] - cols[a][0], cols[b][1] - cols[b][0])
            if overlap > max_column_overlap * narrower:
                return kept
    for i in range(1, n_parts + 1):
        ys, xs = np.nonzero(parts == i)
        height, width = int(ys.max() - ys.min()) + 1, int(xs.max() - xs.min()) + 1
        if height < min_part_aspect * width:
            return kept
    return parts.astype(np.int32)
