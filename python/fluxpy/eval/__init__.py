"""Evaluation helpers (scoring of motion masks against published ground truth)."""

from . import cdnet

__all__ = ["cdnet"]
