"""The main job (``python -m fluxpy demo``) and the paper's motion-detection claim."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from fluxpy import demo, flux_video, synth
from fluxpy.eval import baselines


def test_demo_writes_the_report(tmp_path: Path, capsys) -> None:
    out = tmp_path / "demo"
    assert demo.main(["--out", str(out), "--frames", "30", "--size", "160x120"]) == 0
    printed = capsys.readouterr().out
    assert f"report: {(out / 'report.html').resolve()}" in printed
    page = (out / "report.html").read_text()
    for method in ("flux tensor on IR", "FGR (whole pipeline)", "MOG2 on RGB", "MOG2 on IR"):
        assert method in page
    for needle in ("Tracking", "MOTA", "IDF1", "tracks.txt", "fluxpy Tracker", "IoU tracker"):
        assert needle in page
    assert "tracking: MOTA" in printed
    assert (out / "contact_sheet.png").stat().st_size > 0
    for sub in ("ir", "rgb", "motion", "gt_masks", "masks", "overlays"):
        assert len(list((out / sub).glob("*.png"))) == 30
    rows = np.loadtxt(out / "tracks.txt", delimiter=",", ndmin=2)
    assert rows.shape[1] == 9 and set(rows[:, 0]) <= set(range(1, 31))


def test_demo_cli_errors_are_clear(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "fluxpy", "demo", "--scene", "nope", "--out", str(tmp_path / "x")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 1
    assert "error:" in r.stderr and "crossing" in r.stderr
    assert not (tmp_path / "x").exists()


def test_flux_on_ir_beats_mog2_on_rgb_under_shadows() -> None:
    # The paper's Fig. 6 claim: moving cast shadows and a sweeping cloud shadow fool a
    # background model of the visible channel; the flux tensor on IR does not see them.
    scene = synth.scene("shadows", n_frames=120)
    _, flux = flux_video(scene.ir)
    f_flux = demo.score_masks(flux, scene.cdnet).f_measure
    f_mog2_rgb = demo.score_masks(baselines.mog2_masks(scene.rgb), scene.cdnet).f_measure
    assert f_flux > 2 * f_mog2_rgb, (f_flux, f_mog2_rgb)
    # And no IR motion on the shadow pixels away from the walkers' own blobs.
    shadow = scene.cdnet == synth.CDNET_SHADOW
    assert np.mean(flux[shadow]) < 0.3
