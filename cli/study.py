"""``launch.py study``: the network study, its figures and STUDY.md.

    python launch.py study                 the simulated study (experiments/study/*.toml), 100 trials
    python launch.py study --quick         smoke run: 5 trials, into results/quick-study/
    python launch.py study --wall          the real-network section (wall clock over Zenoh, 12-13 min measured)
    python launch.py study --scheduler tcp://HOST:8786    the sweeps on a Dask cluster (docs/cluster.md)

Exit status: 0 done, 1 the cluster failed, 2 bad input (the cluster is checked first), 130
interrupted (rerun the same command to resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cli.cluster import add_scheduler_flag, local_jobs, probe_cluster
from cli.parsing import OneLineParser
from cli.reproduce import _positive_int
from experiments.results import RunFolderError, writable_folder
from experiments.study.sets import QUICK_TRIALS, STUDY_SETS, load_study_sweeps
from experiments.sweep import SweepError


def _wall_plan(text: str) -> dict:
    """ROBOTS:SCALES[:REPEATS], comma-separated lists: a smaller real-network plan."""
    from experiments.study.wall import REPEATS, SCHEDULE

    parts = text.split(":")
    scales = sorted(SCHEDULE["calibration"])
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        robots = tuple(int(x) for x in parts[0].split(","))
        chosen = tuple(int(x) for x in parts[1].split(","))
        repeats = int(parts[2]) if len(parts) == 3 else REPEATS
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be ROBOTS:SCALES[:REPEATS] (e.g. 6:50,100:2), got {text!r}") from None
    if not all(1 <= n <= 100 for n in robots) or not set(chosen) <= set(scales) or not 1 <= repeats <= 10:
        raise argparse.ArgumentTypeError(f"robots must be 1-100, scales among {', '.join(map(str, scales))}, "
                                         f"repeats 1-10, got {text!r}")
    return {"robots": robots, "scales": chosen, "repeats": repeats}


def parser() -> argparse.ArgumentParser:
    """The flags of `launch.py study`."""
    p = OneLineParser(
        prog="launch.py study",
        description="Run the network study (loss, bursts, latency x memory, radio; LDRT, APF, SN, A-CMOMMT) on the "
                    "ideal engine, resumably, cross-check sampled points on the networked engine, then "
                    "draw the figures and write STUDY.md.",
        epilog=f"Sweep files: experiments/{STUDY_SETS.name}/study-*.toml. Results: OUT/<set>/ as "
               "configurations finish; rerun the same command to resume. --wall runs the real-network "
               "section (wall-clock missions over Zenoh, not deterministic) into OUT/study-wall/.",
    )
    p.add_argument("--jobs", type=_positive_int,
                   help="worker processes (spawn), each with cores/JOBS numba threads (default: the cores)")
    add_scheduler_flag(p)
    p.add_argument("--trials", type=_positive_int,
                   help="trials per configuration, overriding the sweep files (default: theirs, 100)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke run: {QUICK_TRIALS} trials, everything under results/quick-study/ (unless given)")
    p.add_argument("--wall", action="store_true",
                   help="run the real-network section (12-13 minutes measured; not part of CI), then rewrite STUDY.md")
    # Testing and development: a smaller wall-clock plan, ROBOTS:SCALES[:REPEATS] (e.g. 6:50,100:2).
    p.add_argument("--wall-plan", type=_wall_plan, help=argparse.SUPPRESS)
    p.add_argument("--no-crosscheck", action="store_true",
                   help="skip the networked virtual-clock cross-check")
    p.add_argument("--out", type=Path, help="results folder (default results/, or results/quick-study/); given, "
                                            "the figures and the report go inside it too")
    p.add_argument("--figures", type=Path, help="figures folder (default figures/, or OUT/figures with --out or "
                                                "--quick)")
    p.add_argument("--report", type=Path, help="report file (default STUDY.md, or OUT/STUDY.md with --out or "
                                               "--quick)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="one line per finished configuration")
    return p


def output_paths(args: argparse.Namespace) -> tuple[Path, Path, Path]:
    """(results, figures, report): the committed figures/ and STUDY.md only when neither --out
    nor --quick was given; otherwise everything under the results folder."""
    inside = args.out is not None or args.quick
    out = args.out if args.out is not None else Path("results/quick-study" if args.quick else "results")
    figures = args.figures or (out / "figures" if inside else Path("figures"))
    report = args.report or (out / "STUDY.md" if inside else Path("STUDY.md"))
    return out, figures, report


def main(argv: list[str] | None = None) -> int:
    """`launch.py study`: returns the exit status (2 on bad input, 130 if interrupted)."""
    argv = list(sys.argv[2:] if argv is None else argv)
    args = parser().parse_args(argv)
    out, figures, report = output_paths(args)
    command = " ".join(["python launch.py study", *argv])
    jobs = local_jobs(args, "launch.py study")
    if jobs is None:
        return 2
    try:  # one line, exit 2, before anything runs (as `launch.py reproduce`)
        writable_folder(out, "--out")
        writable_folder(figures, "--figures")
        if report.is_dir():
            raise RunFolderError(f"--report {report} is a folder; give a file name")
        writable_folder(report.parent, "--report")
    except RunFolderError as exc:
        sys.stderr.write(f"launch.py study: error: {exc}\n")
        return 2
    from experiments.pools import PoolError
    from experiments.study import run_study, run_wall_section

    try:
        if args.wall:
            runs = run_wall_section(out, figures=figures, report=report, command=command, smoke=args.quick,
                                    **(args.wall_plan or {}))
            print(f"real-network section: {len(runs)} runs in {out / 'study-wall'}; report {report}", flush=True)
            return 0
        trials = args.trials if args.trials is not None else (QUICK_TRIALS if args.quick else None)
        try:
            sweeps = load_study_sweeps(trials)
        except SweepError as exc:
            sys.stderr.write(f"launch.py study: error: {exc}\n")
            return 2
        if args.scheduler is not None:
            probe_cluster(args.scheduler, "launch.py study")  # exits 2 with one line if unusable
        stats, drawn = run_study(sweeps, out, jobs=jobs, figures=figures, report=report, command=command,
                                 crosscheck=not args.no_crosscheck, progress=not args.no_progress,
                                 verbose=args.verbose, scheduler=args.scheduler, smoke=args.quick)
    except SweepError as exc:  # a tuned set whose source could not choose
        sys.stderr.write(f"launch.py study: error: {exc}\n")
        return 2
    except PoolError as exc:
        sys.stderr.write(f"launch.py study: error: {exc}; finished configurations are saved in {out}: run "
                         "the same command again to resume\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write(f"\ninterrupted: finished work is saved in {out}; run the same command again to "
                         "resume\n")
        return 130
    print(f"computed {stats.computed} configurations ({stats.reused} reused across sets, {stats.already_done} "
          f"already done) of {stats.planned} in {stats.wall_seconds:.1f} s wall, {stats.compute_seconds:.1f} s "
          f"in workers, {f'on {args.scheduler}' if args.scheduler else f'--jobs {jobs}'}; report {report} and "
          f"{len(drawn)} figures in {figures}", flush=True)
    return 0
