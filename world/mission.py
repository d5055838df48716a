"""One mission on the ideal engine: trials in chunks, rows written as they finish."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from metrics.plots import plot_snapshot
from metrics.results import ResultWriter
from world.config import Scenario
from world.engine import run_ideal
from world.network import COUNTER_NAMES

CHUNK_TRIALS = 50  # trials per compiled batch: big enough to use both cores, small enough to show progress


def snapshot(s: Scenario, path: Path, trial: int = 0, upto: int | None = None) -> Path:
    """Write trial ``trial``'s picture like the paper's Fig. 2 (ideal engine, recorded run)."""
    one = run_ideal(s.replace(trials=1), record=True, first_trial=trial)
    title = (f"{s.strategy.upper()}: {s.robots} robots, {s.targets} targets, "
             f"sr={s.sensing_radius:g} m, seed {s.seed}, trial {trial}")
    return plot_snapshot(path, one.robot_positions[0], one.target_positions[0], s.sensing_radius,
                         s.arena_size, title=title, upto=upto)


def run_ideal_mission(s: Scenario, out_dir: Path, progress: bool = True,
                      picture: bool = True) -> dict[str, Any]:
    """Run all trials of ``s``, writing config, per-trial rows, summary and snapshot to out_dir."""
    writer = ResultWriter(out_dir, s, "ideal", COUNTER_NAMES)
    try:
        with tqdm(total=s.trials, desc=f"{s.strategy} ideal", unit="trial", file=sys.stderr,
                  disable=not progress, leave=False) as bar:
            for first in range(0, s.trials, CHUNK_TRIALS):
                count = min(CHUNK_TRIALS, s.trials - first)
                result = run_ideal(s.replace(trials=count), first_trial=first)
                for k in range(count):
                    writer.add_trial({
                        "trial": first + k,
                        "observation": float(result.observation[k]),
                        "coverage": float(result.coverage[k]),
                        **{name: int(result.messages[name][k]) for name in COUNTER_NAMES},
                    })
                bar.update(count)
    finally:
        writer.close()
    totals = {name: sum(int(r[name]) for r in writer.rows) for name in COUNTER_NAMES}
    summary = writer.finish({"messages": totals, "out": str(out_dir)})
    if picture:
        snapshot(s, out_dir / "snapshot.png", upto=min(s.steps, int(round(50 / s.dt))))
    return summary
