"""The study in order: the sweeps (resumable), the cross-check, the figures, STUDY.md; and,
as its own step, the real-network section."""

from __future__ import annotations

import importlib
import json
import os
import sys
import threading
import time
from pathlib import Path
from typing import TextIO

from experiments.reproduce import combine, resolve_tuned
from experiments.runner import RunStats, engine_fingerprint, run_sweeps
from experiments.study.crosscheck import run_crosscheck
from experiments.study.report import COMPUTE_FILE, write_study_report
from experiments.study.results import WALL_FOLDER, load_study
from experiments.study.wall import run_wall
from experiments.sweep import Sweep


def _preload() -> threading.Thread:
    # matplotlib takes ~0.6 s to import: do it while the workers compute.
    thread = threading.Thread(target=importlib.import_module, args=("experiments.study.figures",), daemon=True)
    thread.start()
    return thread


def write_report(out: Path, figures: Path, report: Path, command: str, smoke: bool = False,
                 drawn: dict[str, Path] | None = None) -> dict[str, Path]:
    """Draw the figures and write STUDY.md from what ``out`` holds; returns the figures
    (``smoke``: the report says it is a smoke run). ``drawn``: the figures a call just drew
    from the same results, so only the text is written again (it quotes the run's own time)."""
    study = load_study(out)
    if drawn is None:
        from experiments.study.figures import write_figures

        drawn = write_figures(study, figures)
    write_study_report(study, drawn, report, command, engine_fingerprint(), smoke=smoke)
    return drawn


def compute_sweeps(sweeps: list[Sweep], out: Path, *, jobs: int, progress: bool = True, verbose: bool = False,
                   log: TextIO | None = None, scheduler: str | None = None) -> RunStats:
    """Run what ``out`` lacks: the plain sets, then the tuned ones ([tune]: their fields chosen
    from their source's results, experiments.tuning), as `launch.py reproduce` does."""
    plain = [s for s in sweeps if s.tune is None]
    tuned = [s for s in sweeps if s.tune is not None]
    stats = run_sweeps(plain, out, jobs, progress=progress, verbose=verbose, log=log, desc="study",
                       scheduler=scheduler)
    if tuned:
        more = run_sweeps(resolve_tuned(tuned, out), out, jobs, progress=progress, verbose=verbose, log=log,
                          desc="study (tuned)", scheduler=scheduler)
        stats = combine(stats, more)
    return stats


def run_study(sweeps: list[Sweep], out: Path, *, jobs: int, figures: Path, report: Path, command: str,
              crosscheck: bool = True, progress: bool = True, verbose: bool = False,
              log: TextIO | None = None, scheduler: str | None = None,
              smoke: bool = False) -> tuple[RunStats, dict[str, Path]]:
    """Compute what ``out`` lacks (sweeps, then the cross-check), then figures and STUDY.md.
    ``scheduler``: the sweeps on that Dask cluster instead of ``jobs`` local processes
    (experiments.runner.run_sweeps; the cross-check runs here)."""
    log = sys.stdout if log is None else log
    start = time.perf_counter()
    load_before = os.getloadavg()[0]
    preload = _preload()
    stats = compute_sweeps(sweeps, out, jobs=jobs, progress=progress, verbose=verbose, log=log,
                           scheduler=scheduler)
    cross_start = time.perf_counter()
    if crosscheck:
        run_crosscheck(out, log=lambda line: print(line, file=log, flush=True))
    cross_s = time.perf_counter() - cross_start
    preload.join()
    drawn = write_report(out, figures, report, command, smoke)
    total = time.perf_counter() - start
    record = {"finished": time.strftime("%Y-%m-%d %H:%M %Z"), "computed": stats.computed,
              "already_done": stats.already_done, "planned": stats.planned, "jobs": jobs,
              **({"scheduler": scheduler} if scheduler else {}),
              "sweep_wall_s": stats.wall_seconds, "worker_s": stats.compute_seconds, "crosscheck_s": cross_s,
              "total_s": total, "load_before": load_before, "load_after": os.getloadavg()[0]}
    path = Path(out) / COMPUTE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    history = json.loads(path.read_text()).get("runs", []) if path.exists() else []
    path.write_text(json.dumps({"runs": history + [record]}, indent=1) + "\n")
    # the report quotes this record: its text once more with the final numbers (figures as drawn)
    write_report(out, figures, report, command, smoke, drawn=drawn)
    return stats, drawn


def run_wall_section(out: Path, *, figures: Path, report: Path, command: str, log: TextIO | None = None,
                     smoke: bool = False, **plan) -> list[dict]:
    """Run the real-network section (what ``out`` lacks of it), predict it on the ideal engine,
    then redraw and rewrite STUDY.md; the section's cost is recorded in OUT/study-wall-compute.json
    (the section quotes it). ``plan``: wall.run_wall's robots, layouts, scales, repeats, schedule."""
    from experiments.study.wall_predict import predictions
    from experiments.study.wall_section import COMPUTE_FILE as WALL_COMPUTE_FILE

    log = sys.stdout if log is None else log
    start = time.perf_counter()
    load_before = os.getloadavg()[0]
    before = {p.name for p in (Path(out) / WALL_FOLDER).glob("*.json")} if (Path(out) / WALL_FOLDER).is_dir() else set()
    runs = run_wall(out, log=lambda line: print(line, file=log, flush=True), **plan)
    missions = time.perf_counter() - start
    predictions(out, load_study(out).wall)
    predicted = time.perf_counter() - start - missions
    computed = sum(f"{r['name']}.json" not in before for r in runs)
    record = {"finished": time.strftime("%Y-%m-%d %H:%M %Z"), "command": command, "computed": computed,
              "already_done": len(runs) - computed, "missions_s": missions, "predictions_s": predicted,
              "load_before": load_before}
    path = Path(out) / WALL_COMPUTE_FILE
    history = json.loads(path.read_text()).get("runs", []) if path.exists() else []
    drawn = None
    for _ in range(2):  # the report quotes the record: its text written again with its own time
        record.update(total_s=time.perf_counter() - start, load_after=os.getloadavg()[0])
        path.write_text(json.dumps({"runs": history + [record]}, indent=1) + "\n")
        drawn = write_report(out, figures, report, command, smoke, drawn=drawn)
    return runs
