"""Reproduce the paper: its experiment sets run on the ideal engine, then figures and the report.

The paper's five sets are the sweep files in ``experiments/paper/``; the sensitivity sets
(the gains map, each strategy at its best gains on held-out seeds, readings of the paper, sr)
are in ``experiments/sensitivity/``. Results go to
``OUT/<set>/`` as each configuration finishes (experiments.runner: rerunning resumes), then
the figures and REPRODUCTION.md are drawn from those files (experiments.report).
"""

from __future__ import annotations

import importlib
import threading
from dataclasses import fields
from pathlib import Path
from typing import TextIO

from experiments.runner import RunStats, run_sweeps
from experiments.sweep import Sweep, SweepError, load_sweep
from experiments.tuning import resolve

EXPERIMENTS = Path(__file__).resolve().parent
PAPER_SETS = EXPERIMENTS / "paper"
SENSITIVITY_SETS = EXPERIMENTS / "sensitivity"
PARKER_SETS = EXPERIMENTS / "parker"
QUICK_TRIALS = 5


def paper_sweep_files() -> list[Path]:
    """The sweep files of the paper's five experiment sets."""
    return sorted(PAPER_SETS.glob("*.toml"))


def sensitivity_sweep_files() -> list[Path]:
    """The sweep files of the sensitivity sets (gains, readings of the paper, sr, A-CMOMMT's map
    and best), and of A-CMOMMT's check against Parker's baselines."""
    return sorted(SENSITIVITY_SETS.glob("*.toml")) + sorted(PARKER_SETS.glob("*.toml"))


def load_sweeps(files: list[Path], trials: int | None = None) -> list[Sweep]:
    """Validate every sweep file (``trials`` overrides theirs); SweepError if one is wrong or two
    share a name (a name is a results folder)."""
    sweeps = [load_sweep(f, trials=trials) for f in files]
    names = [s.name for s in sweeps]
    for name in names:
        if names.count(name) > 1:
            clash = ", ".join(str(s.path) for s in sweeps if s.name == name)
            raise SweepError(f"two sweep files use the name {name!r} ({clash}); names must be unique")
    return sweeps


def reproduce(sweeps: list[Sweep], out: Path, *, jobs: int, figures: Path | None, report: Path | None,
              progress: bool = True, verbose: bool = False, log: TextIO | None = None,
              smoke: bool = False, scheduler: str | None = None) -> tuple[RunStats, list[Path]]:
    """Compute what ``out`` lacks, then (unless ``report`` is None) draw the figures and write the
    report; returns the run's statistics and the figures written.

    Tuned sets (``[tune]``) run after the others: their fields are chosen from the results of
    their source set (experiments.tuning), which must be in ``out`` by then. ``smoke`` marks
    the report as a smoke run (no verdict count). ``scheduler``: run on that Dask cluster
    instead of ``jobs`` local processes (experiments.runner.run_sweeps).
    """
    if report is not None:
        # matplotlib takes ~0.6 s to import: do it while the workers compute.
        preload = threading.Thread(target=importlib.import_module, args=("experiments.report",),
                                   daemon=True)
        preload.start()
    plain = [s for s in sweeps if s.tune is None]
    tuned = [s for s in sweeps if s.tune is not None]
    stats = (run_sweeps(plain, out, jobs, progress=progress, verbose=verbose, log=log, scheduler=scheduler)
             if plain else RunStats())
    if tuned:
        resolved = resolve_tuned(tuned, out)
        more = run_sweeps(resolved, out, jobs, progress=progress, verbose=verbose, log=log,
                          scheduler=scheduler)
        stats = combine(stats, more)
        sweeps = [s for s in sweeps if s.tune is None] + resolved
    if report is None:
        return stats, []
    preload.join()
    from experiments.report import write_report

    # The results folder may also hold other pipelines' sets (the network study's): the report
    # reads the reproduction's sets and the ones this run was given, no others.
    names = {x.name for x in load_sweeps(paper_sweep_files() + sensitivity_sweep_files())}
    return stats, write_report(sweeps, out, figures, report, smoke=smoke,
                               sets=names | {x.name for x in sweeps})


def resolve_tuned(tuned: list[Sweep], out: Path) -> list[Sweep]:
    """Each tuned set with its fields chosen from its source's results in ``out``."""
    from experiments.report.results import load_set

    return [resolve(s, load_set(out / s.tune.source))[0] for s in tuned]


def combine(a: RunStats, b: RunStats) -> RunStats:
    """The statistics of two runs one after the other."""
    return RunStats(**{f.name: getattr(a, f.name) + getattr(b, f.name) for f in fields(RunStats)})
