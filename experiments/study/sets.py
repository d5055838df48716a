"""The study's sweep files and the names the report gives their settings."""

from __future__ import annotations

from pathlib import Path

from experiments.reproduce import SENSITIVITY_SETS, load_sweeps
from experiments.sweep import Sweep

STUDY_SETS = Path(__file__).resolve().parent
# Sets of other pipelines that study sets are tuned on ([tune] source): run with the study so
# that it regenerates from an empty results folder (the same configurations as REPRODUCTION.md's,
# computed once when both share results/).
SOURCE_FILES = (SENSITIVITY_SETS / "acmommt-map.toml",)
QUICK_TRIALS = 5
SIZES = (6, 12)
STATIC_STRATEGIES = ("sn",)  # robots that never move: no network setting changes them
# Strategies without alpha, beta: each study set's runs of them are in a twin set SET-acmommt,
# at the ranges the [tune] protocol chose on its own map.
GAINLESS_STRATEGIES = ("acmommt",)
LOSSES = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 0.9, 1.0)  # study-loss*.toml
MAP_LOSSES = (0.0, 0.1, 0.3, 0.5, 0.7, 0.9)  # study-lossmap.toml, study-lossbest.toml
LATENCIES = (0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.5, 1.0, 2.0)  # study-latency-n*.toml
BURST_LOSSES = (0.1, 0.2, 0.3, 0.5, 0.7)  # study-burst*.toml
# Cells of the loss map named by what they are (the best cells come from the [tune] protocol)
NAMED_CELLS = {(0.2, 0.1): "the default gains", (0.1, 1.0): "the cell of the paper's levels (REPRODUCTION.md)"}
MEMORY_KEYS = ("memory", "extrapolate", "forget_unanswered")  # what a robot keeps (swarm/memory.py)


def study_sweep_files() -> list[Path]:
    """The sweep files of the simulated study, with the tuning sources it borrows."""
    return sorted(STUDY_SETS.glob("study-*.toml")) + list(SOURCE_FILES)


def load_study_sweeps(trials: int | None = None) -> list[Sweep]:
    """Validated study sweeps (``trials`` overrides theirs); SweepError if one is wrong."""
    return load_sweeps(study_sweep_files(), trials)


def size_point(n: int) -> dict[str, int]:
    """The grid-point keys of n = m."""
    return {"robots": n, "targets": n}


def memory_label(memory: int, extrapolate: bool = False, forget_unanswered: bool = False) -> str:
    """'K=3+x' style label of a memory setting (+x: extrapolation; +f: unanswered neighbours
    inside cr forgotten, no ghosts)."""
    return f"K={memory}" + ("+x" if extrapolate else "") + ("+f" if forget_unanswered and memory else "")
