"""``launch.py reproduce``: the paper's experiment sets, their figures and REPRODUCTION.md.

    python launch.py reproduce                      the paper's sets (experiments/paper/), 100 trials
    python launch.py reproduce --sensitivity        also the sensitivity sets (experiments/sensitivity/):
                                                    the gains map, best against best, readings, sr,
                                                    and A-CMOMMT's (its map, experiments/parker/)
    python launch.py reproduce --quick              smoke run: 5 trials, into results/quick/
    python launch.py reproduce my_sweep.toml --trials 20 --out /tmp/r    everything under /tmp/r
    python launch.py reproduce --scheduler tcp://HOST:8786    on a Dask cluster (docs/cluster.md)

Without --out, results go to results/ and the figures and report to the committed figures/
and REPRODUCTION.md; with --out DIR everything goes under DIR (DIR/figures, DIR/REPRODUCTION.md)
unless --figures or --report say otherwise. Exit status: 0 done, 1 a results file could not be
written or the cluster failed, 2 bad input (the folders, the cluster and the memory the largest
configurations need are checked first), 130 interrupted by Ctrl-C or SIGTERM (rerun the same command to resume).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from cli.cluster import add_scheduler_flag, local_jobs, probe_cluster
from cli.parsing import OneLineParser, add_version, folder, memory_limits, stop_on_sigterm
from experiments.pools import PoolError
from experiments.reproduce import (
    PAPER_SETS,
    QUICK_TRIALS,
    SENSITIVITY_SETS,
    load_sweeps,
    paper_sweep_files,
    reproduce,
    sensitivity_sweep_files,
)
from experiments.results import RunFolderError, writable_folder
from experiments.sweep import Sweep, SweepError
from world.config import ConfigError, check_memory, memory_need


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def parser() -> argparse.ArgumentParser:
    """The flags of `launch.py reproduce`."""
    p = OneLineParser(
        prog="launch.py reproduce",
        description="Run the paper's experiment sets (or the given sweep files) on the ideal "
                    "engine, resumably, then draw the figures and write the report.",
        epilog="Results: OUT/<set>/trials.csv (one row per trial) and OUT/<set>/summary.json "
               "(mean and 95% CI per configuration), written as each configuration finishes; "
               "rerun the same command to resume. Sweep file format: see experiments/sweep.py.",
    )
    p.add_argument("sweeps", nargs="*", type=Path, metavar="SWEEP.toml",
                   help=f"sweep files (default: every experiments/{PAPER_SETS.name}/*.toml)")
    p.add_argument("--jobs", type=_positive_int,
                   help="worker processes (spawn), each with cores/JOBS numba threads; 1 runs "
                        "in this process (default: the number of cores)")
    add_scheduler_flag(p)
    p.add_argument("--trials", type=_positive_int,
                   help="trials per configuration, overriding the sweep files (default: theirs, 100)")
    p.add_argument("--sensitivity", action="store_true",
                   help=f"also run experiments/{SENSITIVITY_SETS.name}/*.toml (the gains map, each strategy "
                        "tuned on it and compared on held-out seeds, readings of the paper, sr; "
                        "A-CMOMMT's map and its check against Parker's baselines, experiments/parker/)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke run: {QUICK_TRIALS} trials, results, figures and report under "
                        "results/quick/ (unless given); the report says it is a smoke run and "
                        "counts no verdicts")
    p.add_argument("--out", type=folder,
                   help="results folder (default results/, or results/quick/); given, the figures "
                        "and the report go inside it too")
    p.add_argument("--figures", type=folder,
                   help="figures folder (default figures/, or OUT/figures with --out or --quick)")
    p.add_argument("--report", type=Path,
                   help="report file (default REPRODUCTION.md, or OUT/REPRODUCTION.md with --out or --quick)")
    p.add_argument("--no-report", action="store_true", help="compute only; no figures, no report")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="one line per finished configuration")
    add_version(p)
    return p


def output_paths(args: argparse.Namespace) -> tuple[Path, Path, Path]:
    """(results, figures, report): the committed figures/ and REPRODUCTION.md only when no
    --out (and no --quick) was given; otherwise everything under the results folder."""
    inside = args.out is not None or args.quick
    out = args.out if args.out is not None else Path("results/quick" if args.quick else "results")
    figures = args.figures or (out / "figures" if inside else Path("figures"))
    report = args.report or (out / "REPRODUCTION.md" if inside else Path("REPRODUCTION.md"))
    return out, figures, report


def check_memory_of(sweeps: list[Sweep], jobs: int, limits: tuple[int, int | None] | None = None,
                    threads: int | None = None, where: str | None = None) -> None:
    """ConfigError unless the largest configuration fits in memory ``jobs`` times over (each
    worker runs all trials of one configuration in one batch; recorded sets keep every state).

    ``limits`` (available, total) bytes per worker, ``threads`` per worker and ``where`` (said in
    the error) describe other workers than this machine's (a Dask cluster's)."""
    threads = threads or max(1, (os.cpu_count() or 1) // jobs)

    def need(c) -> dict[str, int]:
        s = c.scenario
        return {"trials_at_once": s.trials, "threads": threads,
                "recorded_states": (s.steps + 1) * s.trials if c.record else 0}

    pairs = [(sweep, c) for sweep in sweeps for c in sweep.configurations]
    if not pairs:
        return
    sweep, c = max(pairs, key=lambda pair: sum(memory_need(pair[1].scenario, "ideal", **need(pair[1])).values()))
    if limits is None:
        available, total = memory_limits()
        limits = (available // jobs, total // jobs)
    try:
        check_memory(c.scenario, "ideal", *limits, **need(c))
    except ConfigError as exc:
        raise ConfigError(f"{sweep.path}: {exc} ({where or f'per worker, --jobs {jobs}'})") from None


FIGURES_BYTES = 16 * 2**20  # the figures, the animations and the report, at most


def disk_need_of(sweeps: list[Sweep], report: bool) -> int:
    """Bytes the sets' results will take, roughly (a row and its series per trial, a file per
    set), plus the figures and the report."""
    rows = sum(c.scenario.trials for sweep in sweeps for c in sweep.configurations)
    return 64 * 1024 * len(sweeps) + 2048 * rows + (FIGURES_BYTES if report else 0)


def check_free_space(out: Path, sweeps: list[Sweep], report: bool) -> None:
    """RunFolderError (one line) if ``out``'s disk has less room than the sets need."""
    import shutil

    free = shutil.disk_usage(out).free
    need = disk_need_of(sweeps, report)
    if free < need:
        raise RunFolderError(f"--out {out}: {free / 2**20:.1f} MiB free, the sets need about "
                             f"{need / 2**20:.1f} MiB")


def main(argv: list[str] | None = None) -> int:
    """`launch.py reproduce`: returns the exit status (2 on bad input, 130 if interrupted)."""
    args = parser().parse_args(argv)
    files = list(args.sweeps) or paper_sweep_files()
    if args.sensitivity:
        files += sensitivity_sweep_files()
    if not files:
        sys.stderr.write(f"launch.py reproduce: error: no sweep files in {PAPER_SETS}\n")
        return 2
    trials = args.trials if args.trials is not None else (QUICK_TRIALS if args.quick else None)
    out, figures, report_path = output_paths(args)
    jobs = local_jobs(args, "launch.py reproduce")
    if jobs is None:
        return 2
    try:
        sweeps = load_sweeps(files, trials)
        if args.scheduler is None:
            check_memory_of(sweeps, jobs)
        else:
            cluster = probe_cluster(args.scheduler, "launch.py reproduce")
            if cluster.smallest_memory:
                check_memory_of(sweeps, 1, (cluster.smallest_memory, None), cluster.numba_threads,
                                "the smallest Dask worker's memory limit")
        writable_folder(out, "--out")
        check_free_space(out, sweeps, not args.no_report)
        if not args.no_report:
            writable_folder(figures, "--figures")
            if report_path.is_dir():
                raise RunFolderError(f"--report {report_path} is a folder; give a file name")
            writable_folder(report_path.parent, "--report")
    except (SweepError, ConfigError, RunFolderError) as exc:
        sys.stderr.write(f"launch.py reproduce: error: {exc}\n")
        return 2
    stop_on_sigterm()
    start = time.perf_counter()
    try:
        stats, written = reproduce(sweeps, out, jobs=jobs, figures=figures,
                                   report=None if args.no_report else report_path,
                                   progress=not args.no_progress, verbose=args.verbose,
                                   smoke=args.quick, scheduler=args.scheduler)
    except SweepError as exc:  # a tuned set whose source has no results yet
        sys.stderr.write(f"launch.py reproduce: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"\ninterrupted: finished configurations are saved in {out}; "
                         f"run the same command again to resume\n")
        return 130
    except PoolError as exc:
        sys.stderr.write(f"launch.py reproduce: error: {exc}; finished configurations are saved in "
                         f"{out}: run the same command again to resume\n")
        return 1
    except OSError as exc:
        sys.stderr.write(f"launch.py reproduce: error: cannot write {exc.filename or out}: "
                         f"{exc.strerror or exc}; finished configurations are saved in {out}\n")
        return 1
    print(f"computed {stats.computed} configurations ({stats.reused} reused across sets, "
          f"{stats.already_done} already done) of {stats.planned} in {stats.wall_seconds:.1f} s "
          f"wall, {stats.compute_seconds:.1f} s in workers, "
          f"{f'on {args.scheduler}' if args.scheduler else f'--jobs {jobs}'}; results in {out}",
          flush=True)
    if not args.no_report:
        print(f"report {report_path} and {len(written)} figures in {figures} "
              f"({time.perf_counter() - start - stats.wall_seconds:.1f} s)", flush=True)
    return 0
