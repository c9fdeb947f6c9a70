"""The boundary of the compiled module: the exception tree, configs through serde, the named
fields of the tracker's results, and what importing a module pulls in."""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

import fluxpy
from fluxpy import _errors, _fluxpy, synth

# Every exception class with the builtin error it also is.
EXCEPTIONS = {
    "ConfigError": ValueError,
    "ShapeError": ValueError,
    "DtypeError": TypeError,
    "NonFiniteError": ValueError,
    "ModalityError": ValueError,
    "FormatError": ValueError,
    "RegistrationError": ValueError,
}


# --- exceptions ------------------------------------------------------------------------


def test_every_exception_is_a_flux_error_and_its_builtin_error() -> None:
    assert issubclass(fluxpy.FluxError, Exception)
    assert not issubclass(fluxpy.FluxError, (ValueError, TypeError))
    for name, builtin in EXCEPTIONS.items():
        cls = getattr(fluxpy, name)
        assert cls is getattr(_fluxpy, name) is getattr(_errors, name)
        assert issubclass(cls, fluxpy.FluxError), name
        assert issubclass(cls, builtin), name
        assert cls.__mro__[1:3] == (fluxpy.FluxError, builtin), (name, cls.__mro__)
        other = TypeError if builtin is ValueError else ValueError
        assert not issubclass(cls, other), name
        assert cls.__doc__, name
    # The one class defined in Python: an optional dependency is missing (fluxpy[video]).
    missing = fluxpy.MissingDependencyError
    assert missing is _errors.MissingDependencyError
    assert missing.__mro__[1:3] == (fluxpy.FluxError, ImportError), missing.__mro__
    assert set(EXCEPTIONS) | {"FluxError", "MissingDependencyError"} == set(_errors.__all__)


def test_exceptions_raise_catch_and_pickle() -> None:
    with pytest.raises(ValueError, match="no pixels") as info:
        fluxpy.FluxTensor().push(np.zeros((0, 4), np.uint8))
    assert type(info.value) is fluxpy.ShapeError
    back = pickle.loads(pickle.dumps(info.value))
    assert type(back) is fluxpy.ShapeError and str(back) == str(info.value)
    err = fluxpy.DtypeError("x")
    assert isinstance(err, TypeError) and isinstance(err, fluxpy.FluxError)


# --- configs ---------------------------------------------------------------------------


def test_segment_keywords_come_from_the_rust_config() -> None:
    defaults = fluxpy.Segmenter.default_config()
    assert len(defaults) == 30
    assert list(defaults)[:4] == ["sigma", "ir_contrast", "ir_noise_contrast", "rgb_contrast"]
    assert defaults["split"] is True and defaults["fusion"] == "min"
    assert defaults["background_hold"] is False
    assert fluxpy.Segmenter().config == defaults
    nested = fluxpy.Tracker().config["segment"]
    flat = {("split" if k == "enabled" else k): v for t in nested.values() for k, v in t.items()}
    assert flat == defaults
    assert "min_part_fraction=0.15" in repr(fluxpy.Segmenter())


def test_none_keywords_take_the_rust_defaults() -> None:
    assert fluxpy.FluxTensor(n_ds=None, threshold=None).config == fluxpy.FluxTensor().config
    assert fluxpy.FluxTensor().config == {
        "n_ds": 5,
        "n_dt": 5,
        "n_as": 9,
        "n_at": 7,
        "threshold": "auto",
        "closing_radius": 2,
        "fill_holes": True,
        "min_area": 20,
        "noise_factor": 5.0,
    }
    assert fluxpy.FluxTensor(preset="paper").config["threshold"] == 4.0
    assert fluxpy.Segmenter(c=None).config == fluxpy.Segmenter.default_config()
    a = np.zeros((8, 9), np.uint8)
    a[2:6, 2:7] = 255
    g = fluxpy.edge_indicators(a, sigma=None)
    h = fluxpy.edge_indicators(a)
    for x, y in zip(g, h):
        np.testing.assert_array_equal(x, y)
    assert fluxpy.shape_split(a > 0, se1_radius=None).shape == a.shape


def test_numpy_scalars_are_accepted() -> None:
    seg = fluxpy.Segmenter(c=np.float32(2.0), max_iterations=np.int64(50), split=np.bool_(False))
    assert seg.config["c"] == 2.0 and seg.config["max_iterations"] == 50
    assert seg.config["split"] is False
    assert fluxpy.FluxTensor(n_ds=np.int32(3)).config["n_ds"] == 3


@pytest.mark.parametrize(
    ("make", "needle"),
    [
        (lambda: fluxpy.Segmenter(max_iterations="many"), "max_iterations"),
        (lambda: fluxpy.Segmenter(split=1.5), "split"),
        (lambda: fluxpy.Segmenter(margin=2.5), "margin"),
        (lambda: fluxpy.FluxTensor(n_ds="five"), "n_ds"),
        (lambda: fluxpy.FluxTensor(fill_holes=[1]), "fill_holes"),
        (lambda: fluxpy.flux_video(np.zeros((3, 8, 8), np.uint8), min_area=-1), "min_area"),
        (lambda: fluxpy.edge_indicators(np.zeros((4, 4), np.uint8), sigma="x"), "sigma"),
        (lambda: fluxpy.shape_split(np.zeros((4, 4), bool), se1_radius=1.5), "se1_radius"),
        (lambda: fluxpy.Tracker(track={"gate": "far"}), "track.gate"),
        (lambda: fluxpy.Tracker(segment={"contour": {"band": "x"}}), "segment.band"),
        (lambda: fluxpy.Tracker(segment={"contour": {"cc": 1.0}}), "cc"),
        (lambda: fluxpy.Tracker(segment={"cc": 1.0}), 'unknown option "segment.cc"'),
        (lambda: fluxpy.Tracker(flux={"n_dss": 5}), "n_dss"),
        (lambda: fluxpy.Segmenter(fusion=3), "fusion"),
        (lambda: fluxpy.Segmenter(c=object()), '"c"'),
    ],
)
def test_wrong_types_and_unknown_keys_are_config_errors_naming_the_option(
    make: object, needle: str
) -> None:
    with pytest.raises(fluxpy.ConfigError, match=needle):
        make()  # type: ignore[operator]


def test_unknown_names_keep_the_core_message() -> None:
    with pytest.raises(fluxpy.ConfigError) as info:
        fluxpy.Segmenter(color_edge="sobel")
    msg = str(info.value)
    assert 'unknown color_edge "sobel"; use one of: beltrami, cumani, harris, shi_tomasi' in msg


def test_flat_segment_keywords_win_over_tables_in_the_tracker() -> None:
    t = fluxpy.Tracker(segment={"c": 2.0, "contour": {"c": 3.0, "band": 4.0}})
    assert t.config["segment"]["contour"]["c"] == 2.0
    assert t.config["segment"]["contour"]["band"] == 4.0


# --- results ---------------------------------------------------------------------------


def test_tracker_results_have_named_fields() -> None:
    sc = synth.scene("crossing", n_frames=40)
    raw = _fluxpy._Tracker()
    frames = [f for t in range(40) if (f := raw.update(sc.ir[t], sc.rgb[t])) is not None]
    done = raw.finish()
    frames += done.frames
    assert [f.index for f in frames] == list(range(40))
    objects = [o for f in frames for o in f.objects]
    assert objects
    for o in objects:
        x, y, w, h = o.bbox
        cx, cy = o.centroid
        assert o.id >= 1 and o.area > 0 and isinstance(o.in_group, bool)
        assert x <= cx < x + w and y <= cy < y + h
    for f in frames:
        assert f.motion_mask.dtype == bool and f.labels.dtype == np.uint32
        assert f.regions.shape == f.labels.shape
    assert done.trajectories and all(len(t.frames) == len(t.objects) for t in done.trajectories)
    assert {e.kind for e in done.events} >= {"appearance"}

    _, result = fluxpy.track_video(sc.ir, sc.rgb)
    for e in result.events:
        assert isinstance(e, fluxpy.tracking.Event)
        assert (e.frame, e.kind, e.ids) == tuple(e)
    for t in done.trajectories:
        obs = result.observations[t.id]
        cols = fluxpy.tracking.TRAJECTORY_COLUMNS
        assert obs.shape == (len(t.frames), len(cols))
        o = t.objects[0]
        row = dict(zip(cols, obs[0]))
        assert row["frame"] == t.frames[0] and row["area"] == o.area
        assert (row["x"], row["y"]) == o.centroid
        assert (row["bb_left"], row["bb_top"], row["bb_width"], row["bb_height"]) == o.bbox


# --- imports ---------------------------------------------------------------------------


def test_importing_viz_does_not_import_demo() -> None:
    code = (
        "import sys, fluxpy.viz; "
        "bad = [m for m in ('fluxpy.demo', 'fluxpy.eval') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
