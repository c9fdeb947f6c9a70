"""Evaluation: scoring against published ground truth, and the baselines compared against.

Submodules (imported on first use, so ``import fluxpy.eval`` loads neither OpenCV, SciPy nor
py-motmetrics):

* :mod:`~fluxpy.eval.cdnet`: CDnet 2014 mask scores of one video folder.
* :mod:`~fluxpy.eval.masks`: scores of a folder of predicted masks (CDnet or generator layout).
* :mod:`~fluxpy.eval.mot`: MOTChallenge files, MOTA/MOTP/IDF1 via py-motmetrics.
* :mod:`~fluxpy.eval.baselines`: OpenCV MOG2 with the paper's MoG settings, connected
  components, a SORT-like IoU tracker.

Command line: ``python -m fluxpy.eval masks PRED_DIR GT_DIR`` and
``python -m fluxpy.eval mot PRED.txt GT.txt`` (see :mod:`fluxpy.eval.__main__`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from . import baselines, cdnet, masks, mot

__all__ = ["baselines", "cdnet", "masks", "mot"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
