"""Reproduce the paper: run sweep files on the ideal engine, resumably, on every core.

    python launch.py reproduce                      the paper's sets (experiments/*.toml), 100 trials
    python launch.py reproduce --quick              smoke run: 5 trials, into results/quick/
    python launch.py reproduce my_sweep.toml --trials 20 --out /tmp/r

Each configuration (one strategy at one grid point, all its trials at once) is one unit of
work. As each finishes, its per-trial rows are appended to ``OUT/<set>/trials.csv`` and
``OUT/<set>/summary.json`` is rewritten (atomically) with its mean and 95% CI. A rerun reads
both back and computes only what is missing, so an interrupted run loses at most the
configurations that were in flight. A configuration is identified by a hash of its full
scenario (metrics.sweep.configuration_id): change any value and it is recomputed; the same
configuration in two sets (n = m = 6 is in four of them) is computed once. The summary also
records a hash of the engine's source (engine_fingerprint): results of other code are never
reused.

Work is spread over ``--jobs`` worker processes started with ``spawn`` (never fork: numba's
thread pool and Zenoh do not survive it), each with cores/jobs numba threads. Afterwards the
figures and REPRODUCTION.md are generated from the files (metrics.report).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import importlib
import importlib.util
import io
import json
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from metrics.results import json_safe
from metrics.stats import mean_ci95
from metrics.sweep import Configuration, Sweep, SweepError, load_sweep
from world.config import Scenario, scenario_to_dict

SCHEMA = "ldrt-sweep/1"
EXPERIMENTS = Path(__file__).resolve().parent.parent / "experiments"
QUICK_TRIALS = 5


# ---------------------------------------------------------------- work (runs in workers)

def _init_worker(threads: int) -> None:
    """Give each worker its share of the cores before numba starts its thread pool."""
    # Ctrl-C reaches the whole process group: only the parent acts on it (it cancels the
    # pending work and says how to resume); workers finish their configuration and exit.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["NUMBA_NUM_THREADS"] = str(threads)
    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))


def compute(scenario: Scenario, record: bool) -> dict[str, Any]:
    """Run every trial of one configuration on the ideal engine (picklable in and out)."""
    from world.engine import run_ideal  # here, so importing this module stays light

    start = time.perf_counter()
    result = run_ideal(scenario, record=record)
    out = {
        "observation": result.observation.tolist(),
        "coverage": result.coverage.tolist(),
        "seconds": time.perf_counter() - start,
        "worker": os.getpid(),
    }
    if record:
        out["robot_positions"] = result.robot_positions
        out["target_positions"] = result.target_positions
    return out


# The modules whose code decides a configuration's numbers. Their hash is stored with the
# results: after any change to them a resume recomputes instead of mixing old and new numbers.
ENGINE_MODULES = ("world.config", "world.engine", "world.seeding", "world.targets", "world.network",
                  "swarm.control", "swarm.dynamics", "swarm.search", "metrics.observation",
                  "metrics.coverage")


def engine_fingerprint() -> str:
    """Short hash of the source of ENGINE_MODULES (found without importing them)."""
    digest = hashlib.sha256()
    for name in ENGINE_MODULES:
        spec = importlib.util.find_spec(name)
        origin = spec.origin if spec is not None else None
        digest.update(name.encode())
        digest.update(Path(origin).read_bytes() if origin and os.path.exists(origin) else b"?")
    return digest.hexdigest()[:16]


def estimated_cost(s: Scenario) -> float:
    """Relative run time: pairwise force terms and the coverage union dominate."""
    return s.trials * s.steps * (20.0 + s.robots * (s.robots + s.targets))


# ---------------------------------------------------------------- results on disk



def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


@dataclass
class Finished:
    """The per-trial values of one finished configuration."""

    observation: list[float]
    coverage: list[float]
    entry: dict[str, Any]  # its summary.json entry
    tracks: Path | None = None  # .npz of trajectories for recorded sets


@dataclass
class SetStore:
    """``OUT/<set>/``: trials.csv (per-trial rows) and summary.json (per configuration)."""

    sweep: Sweep
    root: Path
    engine: str = ""  # engine_fingerprint() of this run: older results are not reused
    done: dict[str, Finished] = field(default_factory=dict)

    @property
    def folder(self) -> Path:
        return self.root / self.sweep.name

    @property
    def columns(self) -> list[str]:
        return ["config_id", "strategy", *self.sweep.axis_keys, "trial", "observation", "coverage"]

    def load(self) -> None:
        """Read back what a previous run finished; drop rows of anything unfinished or stale."""
        self.folder.mkdir(parents=True, exist_ok=True)
        wanted = {c.id for c in self.sweep.configurations}
        entries: dict[str, dict] = {}
        summary_path = self.folder / "summary.json"
        if summary_path.exists():
            try:
                summary = json.loads(summary_path.read_text())
                if summary.get("schema") == SCHEMA and summary.get("engine") == self.engine:
                    entries = {e["id"]: e for e in summary.get("configurations", [])
                               if e.get("id") in wanted}
            except (json.JSONDecodeError, KeyError, TypeError):
                entries = {}  # unreadable: recompute everything of this set
        rows: dict[str, dict[int, tuple[float, float]]] = {}
        csv_path = self.folder / "trials.csv"
        if csv_path.exists():
            with open(csv_path, newline="") as f:
                reader = csv.DictReader(f)
                if reader.fieldnames == self.columns:
                    for row in reader:
                        try:
                            values = (float(row["observation"]), float(row["coverage"]))
                            rows.setdefault(row["config_id"], {})[int(row["trial"])] = values
                        except (TypeError, ValueError, KeyError):
                            continue  # a row torn by a kill mid-write
        for config_id, entry in entries.items():
            trials = rows.get(config_id, {})
            if sorted(trials) != list(range(entry.get("trials", -1))):
                continue  # summary says done but rows are missing: recompute it
            tracks = self.folder / "tracks" / f"{config_id}.npz"
            if self.sweep.record and not tracks.exists():
                continue
            self.done[config_id] = Finished(
                observation=[trials[k][0] for k in sorted(trials)],
                coverage=[trials[k][1] for k in sorted(trials)],
                entry=entry, tracks=tracks if self.sweep.record else None)
        self._rewrite()

    def _rewrite(self) -> None:
        """Write trials.csv and summary.json holding exactly what is done, in plan order."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        for c in self.sweep.configurations:
            if c.id in self.done:
                writer.writerows(self._rows(c, self.done[c.id]))
        _write_atomic(self.folder / "trials.csv", buf.getvalue())
        self._write_summary()

    def _rows(self, c: Configuration, f: Finished) -> list[list[Any]]:
        point = [c.point[k] for k in self.sweep.axis_keys]
        return [[c.id, c.strategy, *point, trial, repr(obs), repr(cov)]
                for trial, (obs, cov) in enumerate(zip(f.observation, f.coverage))]

    def _write_summary(self) -> None:
        s = self.sweep
        done = [self.done[c.id].entry for c in s.configurations if c.id in self.done]
        summary = {
            "schema": SCHEMA, "engine": self.engine, "set": s.name, "title": s.title,
            "sweep_file": str(s.path),
            "trials": s.trials, "seed": s.seed, "strategies": list(s.strategies),
            "axes": [list(a) for a in s.axes], "total": len(s.configurations),
            "done": len(done), "complete": len(done) == len(s.configurations),
            "configurations": done,
        }
        _write_atomic(self.folder / "summary.json", json.dumps(json_safe(summary), indent=1) + "\n")

    def add(self, c: Configuration, f: Finished) -> None:
        """Append one configuration's rows (flushed), then record it in summary.json."""
        if c.id in self.done:
            return
        with open(self.folder / "trials.csv", "a", newline="") as out:
            csv.writer(out, lineterminator="\n").writerows(self._rows(c, f))
            out.flush()
            os.fsync(out.fileno())
        self.done[c.id] = f
        self._write_summary()


def _entry(c: Configuration, observation: list[float], coverage: list[float], seconds: float,
           run: str, reused_from: str | None = None) -> dict[str, Any]:
    obs_mean, obs_ci = mean_ci95(observation)
    cov_mean, cov_ci = mean_ci95(coverage)
    entry = {
        "id": c.id, "strategy": c.strategy, "point": c.point, "trials": len(observation),
        "observation": {"mean": obs_mean, "ci95": obs_ci},
        "coverage": {"mean": cov_mean, "ci95": cov_ci},
        "seconds": round(seconds, 4), "run": run,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "scenario": scenario_to_dict(c.scenario),
    }
    if reused_from:
        entry["reused_from"] = reused_from
    return entry


# ---------------------------------------------------------------- the run

@dataclass
class RunStats:
    """What one invocation did."""

    planned: int = 0  # configurations over all sets
    already_done: int = 0  # finished by an earlier run (read back)
    reused: int = 0  # identical configuration computed for another set
    computed: int = 0  # computed now
    compute_seconds: float = 0.0  # sum of worker times
    wall_seconds: float = 0.0


def run_sweeps(sweeps: list[Sweep], out: Path, jobs: int, progress: bool = True,
               verbose: bool = False, log=None) -> RunStats:
    """Compute every configuration of `sweeps` not already in `out`, writing as each finishes."""
    from tqdm import tqdm

    log = sys.stdout if log is None else log
    start = time.perf_counter()
    run = f"{os.getpid()}-{time.time_ns()}"
    engine = engine_fingerprint()
    stores = [SetStore(s, out, engine) for s in sweeps]
    for store in stores:
        store.load()
    stats = RunStats(planned=sum(len(s.configurations) for s in sweeps))
    stats.already_done = sum(len(store.done) for store in stores)

    # Finished anywhere -> copy into every set that needs it; unfinished -> one job per id.
    pending: dict[str, list[tuple[SetStore, Configuration]]] = {}
    for store in stores:
        for c in store.sweep.configurations:
            if c.id not in store.done:
                pending.setdefault(c.id, []).append((store, c))
    for config_id in list(pending):
        source = next((s for s in stores if config_id in s.done), None)
        if source is not None:
            for store, c in pending.pop(config_id):
                _store(store, c, source.done[config_id], source.sweep.name, run)
                stats.reused += 1
    if stats.already_done:
        print(f"resuming: {stats.already_done} of {stats.planned} configurations already done, "
              f"computing {len(pending)}", file=log, flush=True)

    order = sorted(pending, key=lambda i: -estimated_cost(pending[i][0][1].scenario))
    bar = tqdm(total=len(order), unit="config", desc="reproduce", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)

    def finish(config_id: str, result: dict[str, Any]) -> None:
        targets = pending.pop(config_id)
        first_store, first = targets[0]
        tracks = None
        if first.record:
            tracks = first_store.folder / "tracks" / f"{config_id}.npz"
            tracks.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(tracks, robot_positions=result["robot_positions"],
                                target_positions=result["target_positions"])
        entry = _entry(first, result["observation"], result["coverage"], result["seconds"], run)
        done = Finished(result["observation"], result["coverage"], entry, tracks)
        for k, (store, c) in enumerate(targets):
            _store(store, c, done, first_store.sweep.name if k else None, run)
            stats.reused += 1 if k else 0
        stats.computed += 1
        stats.compute_seconds += result["seconds"]
        bar.update(1)
        if verbose:
            point = " ".join(f"{k}={v}" for k, v in first.point.items())
            message = (f"done {first.set_name} {first.strategy} {point} "
                       f"observation {entry['observation']['mean']:.2f} "
                       f"coverage {entry['coverage']['mean']:.2f} ({result['seconds']:.2f} s)")
            bar.write(message, file=log)
            log.flush()

    try:
        if not order:
            pass
        elif jobs == 1:
            for config_id in order:
                finish(config_id, compute(pending[config_id][0][1].scenario,
                                          pending[config_id][0][1].record))
        else:
            threads = max(1, (os.cpu_count() or 1) // jobs)
            with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn"),
                                     initializer=_init_worker, initargs=(threads,)) as pool:
                futures = {}
                try:
                    for config_id in order:
                        c = pending[config_id][0][1]
                        futures[pool.submit(compute, c.scenario, c.record)] = config_id
                    remaining = set(futures)
                    while remaining:
                        finished, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                        for future in finished:
                            finish(futures[future], future.result())
                except BaseException:
                    for future in futures:
                        future.cancel()
                    raise
    finally:
        bar.close()
        stats.wall_seconds = time.perf_counter() - start
    return stats


def _store(store: SetStore, c: Configuration, source: Finished, reused_from: str | None,
           run: str) -> None:
    entry = source.entry
    if reused_from is not None or entry["id"] != c.id or entry["strategy"] != c.strategy:
        entry = dict(entry, point=c.point, reused_from=reused_from or entry.get("reused_from"))
    tracks = source.tracks
    if store.sweep.record and source.tracks is not None:
        tracks = store.folder / "tracks" / f"{c.id}.npz"
        if tracks != source.tracks:
            tracks.parent.mkdir(parents=True, exist_ok=True)
            tracks.write_bytes(source.tracks.read_bytes())
    store.add(c, Finished(source.observation, source.coverage, entry, tracks))


# ---------------------------------------------------------------- command line

class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (the project's CLI rule)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        sys.exit(2)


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
    p = _Parser(
        prog="launch.py reproduce",
        description="Run the paper's experiment sets (or the given sweep files) on the ideal "
                    "engine, resumably, then draw the figures and write the report.",
        epilog="Results: OUT/<set>/trials.csv (one row per trial) and OUT/<set>/summary.json "
               "(mean and 95%% CI per configuration), written as each configuration finishes; "
               "rerun the same command to resume. Sweep file format: see metrics/sweep.py.",
    )
    p.add_argument("sweeps", nargs="*", type=Path, metavar="SWEEP.toml",
                   help=f"sweep files (default: every {EXPERIMENTS.name}/*.toml)")
    p.add_argument("--jobs", type=_positive_int, default=os.cpu_count() or 1,
                   help="worker processes (spawn), each with cores/JOBS numba threads; 1 runs "
                        "in this process (default: the number of cores)")
    p.add_argument("--trials", type=_positive_int,
                   help="trials per configuration, overriding the sweep files (default: theirs, 100)")
    p.add_argument("--sensitivity", action="store_true",
                   help=f"also run {EXPERIMENTS.name}/sensitivity/*.toml (gains, readings, sr)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke run: {QUICK_TRIALS} trials, results, figures and report under "
                        "results/quick/ (unless given)")
    p.add_argument("--out", type=Path, help="results folder (default results/, or results/quick/)")
    p.add_argument("--figures", type=Path,
                   help="figures folder (default figures/, or OUT/figures with --quick)")
    p.add_argument("--report", type=Path,
                   help="report file (default REPRODUCTION.md, or OUT/REPRODUCTION.md with --quick)")
    p.add_argument("--no-report", action="store_true", help="compute only; no figures, no report")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="one line per finished configuration")
    return p


def main(argv: list[str] | None = None) -> int:
    """`launch.py reproduce`: returns the exit status (2 on bad input, 130 if interrupted)."""
    args = parser().parse_args(argv)
    files = list(args.sweeps) or sorted(EXPERIMENTS.glob("*.toml"))
    if args.sensitivity:
        files += sorted((EXPERIMENTS / "sensitivity").glob("*.toml"))
    if not files:
        sys.stderr.write(f"launch.py reproduce: error: no sweep files in {EXPERIMENTS}\n")
        return 2
    trials = args.trials if args.trials is not None else (QUICK_TRIALS if args.quick else None)
    out = args.out or Path("results/quick" if args.quick else "results")
    figures = args.figures or (out / "figures" if args.quick else Path("figures"))
    report_path = args.report or (out / "REPRODUCTION.md" if args.quick else Path("REPRODUCTION.md"))
    try:
        sweeps = [load_sweep(f, trials=trials) for f in files]
    except SweepError as exc:
        sys.stderr.write(f"launch.py reproduce: error: {exc}\n")
        return 2
    names = [s.name for s in sweeps]
    for name in names:
        if names.count(name) > 1:
            clash = ", ".join(str(s.path) for s in sweeps if s.name == name)
            sys.stderr.write(f"launch.py reproduce: error: two sweep files use the name "
                             f"{name!r} ({clash}); names must be unique\n")
            return 2
    if not args.no_report:
        # matplotlib takes ~0.6 s to import: do it while the workers compute.
        preload = threading.Thread(target=importlib.import_module, args=("metrics.report",),
                                   daemon=True)
        preload.start()
    try:
        stats = run_sweeps(sweeps, out, args.jobs, progress=not args.no_progress,
                           verbose=args.verbose)
    except KeyboardInterrupt:
        sys.stderr.write(f"\ninterrupted: finished configurations are saved in {out}; "
                         f"run the same command again to resume\n")
        return 130
    print(f"computed {stats.computed} configurations ({stats.reused} reused across sets, "
          f"{stats.already_done} already done) of {stats.planned} in {stats.wall_seconds:.1f} s "
          f"wall, {stats.compute_seconds:.1f} s in workers, --jobs {args.jobs}; results in {out}",
          flush=True)
    if not args.no_report:
        preload.join()
        from metrics.report import write_report

        start = time.perf_counter()
        written = write_report(sweeps, out, figures, report_path)
        print(f"report {report_path} and {len(written)} figures in {figures} "
              f"({time.perf_counter() - start:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
