"""Scaling curves: ``python -m bench.scaling``.

How both engines scale with the swarm at the paper's density (``density`` 12 robots per
100 x 100 m, so the arena grows with n; m = n targets; LDRT, the defaults otherwise):

- **ideal**: robot-steps per second of ``world.engine.run_ideal`` (coverage every step) for
  n = 6 ... 10,000; each point is the best of ``--repeat`` runs of enough trials and steps to
  take about ``--seconds`` (after a warm-up that compiles or loads numba's cache);
- **networked**: ticks per second of the virtual-clock mission as ``launch.py`` runs it (a
  broker process and agent processes over Zenoh on loopback; one robot per process up to 24,
  then at most ``--max-processes`` agent processes), its start-up (call to first tick) and the
  broker process's peak memory.

It prints a Markdown table per engine (with the load average before each point: the machine
may be shared), writes the measurements as JSON, and draws both curves against n on log axes
with the targets as marks (PNG; BENCHMARKS.md, "Scaling")::

    python -m bench.scaling                                      # everything (several minutes)
    python -m bench.scaling --ideal 6 100 1000 --networked 6 100 --out /tmp/scaling.png
    python -m bench.scaling --networked                          # ideal engine only
    python -m bench.scaling --ideal --keep                       # networked again, ideal kept
    python -m bench.scaling --ideal --networked --crossover 24 32 48 64 96 128 --out /tmp/crossover.png

``--crossover`` times the ideal engine's two steps against each other (CPU per robot-step of
the all-pairs step and of world.local_step's, both forced with run_ideal(cells=...)): where
they cross is world.local_step.LOCAL_MIN_N.

``--features`` times the ideal engine at the given n with the network study's features
(FEATURES: memory 3 with loss 0.3, the soft radio) beside the disc radio with memory 0, as
the ideal points are timed, each against the first, in robot-steps per second and in CPU per
robot-step (what a step costs, whether the run got one core or two)::

    python -m bench.scaling --ideal --networked --features 1000 10000

``--coverage-share`` times the ideal engine with exact coverage (eq. 2) every step against
the same run without it (run_ideal(coverage=False)), alternated, CPU time: coverage's share of
the step::

    python -m bench.scaling --ideal --networked --coverage-share 1000 10000 --out /tmp/share.png
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

from world.config import PAPER_DENSITY, Scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "figures" / "scaling.png"  # committed: BENCHMARKS.md shows it
IDEAL_N = (6, 12, 30, 100, 300, 1000, 3000, 10000)
NETWORKED_N = (6, 12, 24, 100, 300, 1000)
# The targets set for the engines at this density, drawn as marks: (n, rate).
IDEAL_TARGETS = ((1000, 2.0e6), (10000, 1.5e6))
NETWORKED_TARGETS = ((100, 200.0), (1000, 25.0))
# --features: the models timed beside the first (the paper's exchange on the disc radio).
FEATURES = {
    "disc radio, memory 0": {},
    "memory 3, loss 0.3": {"memory": 3, "network": {"loss": 0.3}},
    "soft radio": {"network": {"radio": "soft"}},
}


def at_density(n: int, density: float, **fields) -> Scenario:
    """n robots and n targets in the arena that gives them ``density`` robots per 100 x 100 m."""
    return scenario_from_dict({"robots": n, "targets": n, "density": density, **fields})


def time_ideal_point(n: int, density: float, seconds: float, repeat: int, **fields) -> dict:
    """Robot-steps per second of the ideal engine at n = m, with a run of about ``seconds``
    (``fields``: more of the scenario, e.g. a FEATURES entry)."""
    from world.engine import run_ideal

    trials, steps = 2, 20  # two trials: both numba threads busy
    while True:  # grow the run until it takes long enough to time
        s = at_density(n, density, trials=trials, duration=float(steps), **fields)
        start, cpu = time.perf_counter(), time.process_time()
        run_ideal(s)
        wall = time.perf_counter() - start
        cpu = time.process_time() - cpu
        if wall >= seconds or steps >= 1000 and trials >= 100:
            break
        grow = min(10.0, max(1.2, 1.1 * seconds / max(wall, 1e-3)))
        if steps < 1000:
            steps = min(1000, int(steps * grow))
        else:
            trials = min(100, int(trials * grow))
    best, best_cpu = wall, cpu
    for _ in range(repeat - 1):
        start, cpu = time.perf_counter(), time.process_time()
        run_ideal(s)
        wall = time.perf_counter() - start
        if wall < best:
            best, best_cpu = wall, time.process_time() - cpu
    # CPU seconds (all threads) beside the wall: wall * cores well above CPU means the run
    # waited for cores that other work held.
    return {"n": n, "arena_m": s.arena_size, "trials": trials, "steps": s.steps, "wall_s": best,
            "cpu_s": best_cpu, "robot_steps_per_s": n * trials * s.steps / best}


def time_crossover_point(n: int, density: float, repeat: int) -> dict:
    """CPU nanoseconds per robot-step of the ideal engine's all-pairs and local steps at n = m
    (CPU time: what each step costs, whatever else the machine runs)."""
    from world.engine import run_ideal

    trials, steps = 2, min(5000, max(50, 200_000 // n))
    s = at_density(n, density, trials=trials, duration=float(steps))
    run_ideal(s.replace(duration=2.0), cells=True)  # compile or load both before timing
    point = {"n": n, "trials": trials, "steps": s.steps}
    for name, cells in (("all_pairs_ns", False), ("local_ns", True)):
        best = math.inf
        for _ in range(repeat):
            cpu = time.process_time()
            run_ideal(s, cells=cells)
            best = min(best, time.process_time() - cpu)
        point[name] = best / (n * trials * s.steps) * 1e9
    return point


def time_coverage_share_point(n: int, density: float, repeat: int) -> dict:
    """CPU seconds of the ideal engine at n = m with and without exact coverage (the same run
    otherwise: coverage changes nothing else), best of ``repeat`` each, alternated."""
    from world.engine import run_ideal

    trials, steps = 2, min(1000, max(20, 400_000 // n))
    s = at_density(n, density, trials=trials, duration=float(steps))
    run_ideal(s.replace(duration=2.0))  # compile or load both before timing
    run_ideal(s.replace(duration=2.0), coverage=False)
    best = {True: math.inf, False: math.inf}
    for _ in range(repeat):
        for coverage in (True, False):
            cpu = time.process_time()
            run_ideal(s, coverage=coverage)
            best[coverage] = min(best[coverage], time.process_time() - cpu)
    return {"n": n, "trials": trials, "steps": s.steps, "with_s": best[True], "without_s": best[False],
            "share": (best[True] - best[False]) / best[True],
            "coverage_us": (best[True] - best[False]) / (trials * s.steps) * 1e6}


def time_networked_point(n: int, density: float, ticks: int, max_processes: int) -> dict:
    """Ticks per second, start-up and broker peak memory of a networked mission at n = m."""
    import asyncio
    import tempfile

    from runtime.local import run_networked_mission

    per = 1 if n <= 24 else -(-n // max_processes)
    s = at_density(n, density, duration=float(ticks))
    with tempfile.TemporaryDirectory(prefix="ldrt-scaling-") as out:
        summary = asyncio.run(run_networked_mission(s, Path(out), agents_per_process=per,
                                                    progress=False, picture=False))
    t = summary["timing"]
    return {"n": n, "arena_m": s.arena_size, "ticks": ticks, "robots_per_process": per,
            "agent_processes": -(-n // per), "startup_s": t["startup_s"],
            "ticks_per_s": t["ticks_per_s"], "broker_peak_rss_mib": t.get("broker_peak_rss_mib")}


def draw(ideal: list[dict], networked: list[dict], path: Path, note: str) -> Path:
    """Both curves against n, log-log, with the targets as marks."""
    from matplotlib.figure import Figure

    from experiments.plots import _save

    fig = Figure(figsize=(10, 4.2))
    left, right = fig.subplots(1, 2)
    panels = ((left, ideal, "robot_steps_per_s", IDEAL_TARGETS, "robot-steps / s",
               "ideal engine (coverage every step)"),
              (right, networked, "ticks_per_s", NETWORKED_TARGETS, "ticks / s",
               "networked engine (virtual clock, loopback)"))
    for ax, points, key, targets, ylabel, title in panels:
        if points:
            ax.plot([p["n"] for p in points], [p[key] for p in points], "o-", color="tab:red",
                    label="measured")
        ax.plot([n for n, _ in targets], [r for _, r in targets], "k^", fillstyle="none",
                markersize=9, label="target")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("robots n (= targets m), density 12 per 100 x 100 m")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(note, fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def _ints(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    """Measure, print the tables, write the JSON and the PNG."""
    p = argparse.ArgumentParser(prog="python -m bench.scaling", description=__doc__.splitlines()[0])
    p.add_argument("--ideal", type=_ints, nargs="*", default=list(IDEAL_N), metavar="N",
                   help=f"robot counts for the ideal engine (default {' '.join(map(str, IDEAL_N))}; "
                        "none: skip)")
    p.add_argument("--networked", type=_ints, nargs="*", default=list(NETWORKED_N), metavar="N",
                   help=f"robot counts for the networked engine (default "
                        f"{' '.join(map(str, NETWORKED_N))}; none: skip)")
    p.add_argument("--crossover", type=_ints, nargs="*", default=[], metavar="N",
                   help="robot counts at which to time the ideal engine's all-pairs step against its local "
                        "step (default none)")
    p.add_argument("--features", type=_ints, nargs="*", default=[], metavar="N",
                   help="robot counts at which to time the ideal engine with memory 3 + loss 0.3 and with the "
                        "soft radio beside the disc radio with memory 0 (default none)")
    p.add_argument("--coverage-share", type=_ints, nargs="*", default=[], metavar="N",
                   help="robot counts at which to time the ideal engine with exact coverage against "
                        "without it (default none)")
    p.add_argument("--density", type=float, default=PAPER_DENSITY,
                   help="robots per 100 x 100 m (default 12, the paper's largest swarm)")
    p.add_argument("--seconds", type=float, default=2.0, help="ideal: about this long per run (default 2)")
    p.add_argument("--repeat", type=_ints, default=3, help="ideal: best of this many runs (default 3)")
    p.add_argument("--ticks", type=_ints, default=200, help="networked: ticks per mission (default 200)")
    p.add_argument("--max-processes", type=_ints, default=8,
                   help="networked: agent processes beyond n = 24 (default 8)")
    p.add_argument("--keep", action="store_true",
                   help="keep the points of an engine left out (--ideal or --networked with no N) "
                        "from the JSON already beside --out")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT,
                   help="the PNG (default figures/scaling.png); the JSON goes beside it")
    args = p.parse_args(argv)

    import numba

    from world.engine import run_ideal

    start = time.perf_counter()
    run_ideal(Scenario(trials=2, duration=10))
    warm = time.perf_counter() - start
    header = (f"python {platform.python_version()}, numba {numba.__version__}, {os.cpu_count()} cores, "
              f"{numba.get_num_threads()} numba threads; density {args.density:g} per 100 x 100 m, "
              f"m = n, LDRT; first call {warm:.2f} s")
    print(header)
    ideal, networked = [], []
    if args.ideal:
        print("\n| n = m | arena (m) | trials x steps | wall (best of "
              f"{args.repeat}) | CPU of that run | robot-steps/s | load average before |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
    for n in args.ideal:
        load = os.getloadavg()[0]
        point = {**time_ideal_point(n, args.density, args.seconds, args.repeat), "load": load}
        ideal.append(point)
        print(f"| {n:,} | {point['arena_m']:.1f} | {point['trials']} x {point['steps']} | "
              f"{point['wall_s']:.3f} s | {point['cpu_s']:.3f} s | {point['robot_steps_per_s'] / 1e6:.2f} M | "
              f"{load:.2f} |", flush=True)
    crossover = []
    if args.crossover:
        print(f"\n| n = m | trials x steps | all-pairs step (CPU ns per robot-step, best of {args.repeat}) "
              "| local step | local / all pairs | load average before |")
        print("| --- | --- | --- | --- | --- | --- |")
    for n in args.crossover:
        load = os.getloadavg()[0]
        point = {**time_crossover_point(n, args.density, args.repeat), "load": load}
        crossover.append(point)
        print(f"| {n:,} | {point['trials']} x {point['steps']} | {point['all_pairs_ns']:.0f} | "
              f"{point['local_ns']:.0f} | {point['local_ns'] / point['all_pairs_ns']:.2f} | {load:.2f} |", flush=True)
    features = []
    if args.features:
        print(f"\n| n = m | model | trials x steps | wall (best of {args.repeat}) | CPU of that run | robot-steps/s "
              f"| against {next(iter(FEATURES))} | CPU per robot-step | against {next(iter(FEATURES))} "
              "| load average before |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for n in args.features:
        base = base_cpu = None
        for model, fields in FEATURES.items():
            run_ideal(at_density(12, args.density, duration=2.0, **fields), cells=True)  # compile or load it first
            load = os.getloadavg()[0]
            point = {**time_ideal_point(n, args.density, args.seconds, args.repeat, **fields), "model": model,
                     "load": load}
            # CPU per robot-step beside the rate: on a shared machine a run may get one core or two
            point["cpu_us_per_robot_step"] = point["cpu_s"] / (n * point["trials"] * point["steps"]) * 1e6
            base = base or point["robot_steps_per_s"]
            base_cpu = base_cpu or point["cpu_us_per_robot_step"]
            features.append(point)
            print(f"| {n:,} | {model} | {point['trials']} x {point['steps']} | {point['wall_s']:.3f} s | "
                  f"{point['cpu_s']:.3f} s | {point['robot_steps_per_s'] / 1e6:.2f} M | "
                  f"{point['robot_steps_per_s'] / base:.2f} | {point['cpu_us_per_robot_step']:.2f} us | "
                  f"{point['cpu_us_per_robot_step'] / base_cpu:.2f} | {load:.2f} |", flush=True)
    shares = []
    if args.coverage_share:
        print(f"\n| n = m | trials x steps | CPU with coverage (best of {args.repeat}) | without | "
              "coverage's share of the step | coverage per configuration | load average before |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
    for n in args.coverage_share:
        load = os.getloadavg()[0]
        point = {**time_coverage_share_point(n, args.density, args.repeat), "load": load}
        shares.append(point)
        print(f"| {n:,} | {point['trials']} x {point['steps']} | {point['with_s']:.3f} s | "
              f"{point['without_s']:.3f} s | {100 * point['share']:.1f}% | {point['coverage_us']:.0f} us | "
              f"{load:.2f} |", flush=True)
    if args.networked:
        print("\n| n = m | arena (m) | robots/process | agent processes | ticks | start-up (s) | ticks/s | "
              "broker peak memory (MiB) | load average before |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for n in args.networked:
        load = os.getloadavg()[0]
        point = {**time_networked_point(n, args.density, args.ticks, args.max_processes), "load": load}
        networked.append(point)
        memory = point["broker_peak_rss_mib"]
        print(f"| {n:,} | {point['arena_m']:.1f} | {point['robots_per_process']} | "
              f"{point['agent_processes']} | {point['ticks']} | {point['startup_s']:.2f} | "
              f"{point['ticks_per_s']:.1f} | {'-' if memory is None else f'{memory:.0f}'} | {load:.2f} |",
              flush=True)
    load = os.getloadavg()[0]
    print(f"\nload average {load:.2f} at the end")
    kept = {}
    if args.keep and args.out.with_suffix(".json").exists():
        kept = json.loads(args.out.with_suffix(".json").read_text())
        ideal = ideal or kept.get("ideal", [])
        networked = networked or kept.get("networked", [])
    when = time.strftime("%Y-%m-%d %H:%M")
    note = (f"python -m bench.scaling, {when}, {os.cpu_count()} cores; load average "
            f"{min([q['load'] for q in ideal + networked] + [load]):.1f}-"
            f"{max([q['load'] for q in ideal + networked] + [load]):.1f}")
    path = draw(ideal, networked, args.out, note)
    data = {"header": header, "when": when, "density": args.density, "ideal": ideal,
            "networked": networked, "crossover": crossover, "features": features, "coverage_share": shares,
            "load_at_end": load}
    json_path = path.with_suffix(".json")
    json_path.write_text(json.dumps(data, indent=1, default=lambda v: None if v != v else v) + "\n")
    print(f"figure {path}, data {json_path}")
    return 0 if all(math.isfinite(q["ticks_per_s"]) for q in networked) else 1


if __name__ == "__main__":
    sys.exit(main())
