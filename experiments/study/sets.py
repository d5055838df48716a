"""The study's sweep files and the names the report gives their settings."""

from __future__ import annotations

from pathlib import Path

from experiments.reproduce import load_sweeps
from experiments.sweep import Sweep

STUDY_SETS = Path(__file__).resolve().parent
QUICK_TRIALS = 5
GAINS = {"default": (0.2, 0.1), "tuned": (0.15, 1.0)}  # (alpha, beta)
GAIN_LABELS = {"default": "default gains (alpha 0.2, beta 0.1)",
               "tuned": "gains where LDRT leads (alpha 0.15, beta 1)"}
SIZES = (6, 12)
STATIC_STRATEGIES = ("sn",)  # robots that never move: no network setting changes them
# Strategies without alpha, beta: the study sets run them at the default gains only ([[skip]]);
# tables and figures show those runs under both settings, the findings count them once.
GAINLESS_STRATEGIES = ("acmommt",)
LOSSES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0)
LATENCIES = (0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0)
MEMORIES = ((0, False), (1, False), (1, True), (3, False), (3, True), (10, False), (10, True))


def study_sweep_files() -> list[Path]:
    """The sweep files of the simulated study."""
    return sorted(STUDY_SETS.glob("study-*.toml"))


def load_study_sweeps(trials: int | None = None) -> list[Sweep]:
    """Validated study sweeps (``trials`` overrides theirs); SweepError if one is wrong."""
    return load_sweeps(study_sweep_files(), trials)


def gains_point(gains: str) -> dict[str, float]:
    """The grid-point keys of a gain setting."""
    alpha, beta = GAINS[gains]
    return {"alpha": alpha, "beta": beta}


def size_point(n: int) -> dict[str, int]:
    """The grid-point keys of n = m."""
    return {"robots": n, "targets": n}


def memory_label(memory: int, extrapolate: bool) -> str:
    """'K=3+x' style label of a memory setting."""
    return f"K={memory}" + ("+x" if extrapolate else "")
