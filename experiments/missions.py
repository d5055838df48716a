"""One mission on the ideal engine, written to its run folder as it runs
(:func:`run_ideal_mission`: trials in compiled chunks, a row per trial as each finishes), and
what every mission draws and records: the snapshot, the animation, the MCAP file. The
broker's side of a networked mission is experiments.served_mission.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from experiments.results import ResultWriter
from experiments.titles import network_settings
from world.config import Scenario
from world.engine import run_ideal
from world.network import COUNTER_NAMES

CHUNK_TRIALS = 50  # trials per compiled batch: big enough to use both cores, small enough to show progress
CHUNK_SERIES_BYTES = 256 * 2**20  # a batch's per-step series stay below this (long missions: smaller batches)
SNAPSHOT_SECONDS = 50.0  # the paper's Figs. 2-4 show the swarm after 50 s


def chunk_trials(s: Scenario) -> int:
    """Trials per compiled batch of a mission: CHUNK_TRIALS, fewer when the missions are long."""
    return max(1, min(CHUNK_TRIALS, s.trials, CHUNK_SERIES_BYTES // (16 * s.steps)))


def snapshot_steps(s: Scenario) -> int:
    """Steps the snapshot shows: SNAPSHOT_SECONDS, or the whole mission if shorter."""
    return min(s.steps, int(round(SNAPSHOT_SECONDS / s.dt)))


def peak_memory_mib() -> float | None:
    """This process's peak resident memory in MiB (VmHWM; ru_maxrss would carry a parent's peak
    across fork and exec), or None where /proc does not say."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


def ideal_memory_need(s: Scenario) -> dict[str, int]:
    """The arguments of world.config.memory_need for an ideal-engine mission of ``s``."""
    import numba

    return {"trials_at_once": chunk_trials(s), "threads": numba.config.NUMBA_NUM_THREADS,
            "recorded_states": snapshot_steps(s) + 1}


def snapshot_title(s: Scenario, upto: int, trial: int = 0, engine: str = "") -> str:
    """Three lines that fit the picture: what, when; the scenario; its network."""
    when = f"after {upto * s.dt:g} s" if upto < s.steps else f"whole mission ({s.duration:g} s)"
    return (f"{s.strategy.upper()} {when}{f' ({engine})' if engine else ''}\n"
            f"{s.robots} robots, {s.targets} targets, sr = {s.sensing_radius:g} m, "
            f"seed {s.seed}, trial {trial}\n{network_settings(s)}")


def snapshot(s: Scenario, path: Path, trial: int = 0, upto: int | None = None) -> Path:
    """Write trial ``trial``'s picture like the paper's Fig. 2 (ideal engine, recorded run)."""
    from experiments.plots import plot_snapshot  # matplotlib: only when drawing

    upto = s.steps if upto is None else upto
    # Only the steps drawn are simulated: every draw is counter-based, so the first `upto`
    # steps of a shorter mission are those of the full one.
    one = run_ideal(s.replace(trials=1, duration=upto * s.dt) if upto > 0 else s.replace(trials=1),
                    record=True, first_trial=trial)
    return plot_snapshot(path, one.robot_positions[0], one.target_positions[0], s.sensing_radius,
                         s.arena_size, title=snapshot_title(s, upto, trial), upto=upto)


def animate(s: Scenario, path: Path, robot_positions, target_positions, *, engine: str,
            ticks: int | None, failures=()) -> Path:
    """Write trial 0's animation (experiments.animation) to ``path``."""
    from experiments.animation import animation_title, film_of_run, render  # matplotlib

    film = film_of_run(s, 0, robot_positions, target_positions, failures=failures,
                       title=animation_title(s, engine))
    return render(film, path, ticks=ticks)


def record_ideal_trial(s: Scenario, path: Path, trial: int = 0) -> Path:
    """Write trial ``trial`` of ``s`` on the ideal engine as an MCAP file (runtime.recording):
    the trial is run again with every state kept, and who heard whom replayed from it
    (world.links), tick by tick as the file is written."""
    from runtime.recording import write_trial
    from world.config import scenario_to_dict
    from world.links import replay_links

    one = run_ideal(s.replace(trials=1), record=True, first_trial=trial)
    heard, _ = replay_links(s, trial, one.robot_positions[0])
    return write_trial(path, s, engine="ideal", trial=trial, robot_track=one.robot_positions[0],
                       target_track=one.target_positions[0], observation=one.observation_series[0],
                       coverage=one.coverage_series[0], heard=heard,
                       counters={name: int(one.messages[name][0]) for name in COUNTER_NAMES},
                       config=scenario_to_dict(s))


def say(line: str) -> None:
    """One line on stderr, at once (the compile announcements of the ideal engine)."""
    print(line, file=sys.stderr, flush=True)


def load_ideal_engine(s: Scenario, log=say) -> float:
    """Load the ideal engine's compiled code for runs of ``s``'s kind, or compile it (the
    first run after an install or an edit: announced, with a line of progress every few
    seconds, runtime.warmup); returns the seconds it took. One step of one trial: the
    compiled code does not depend on sizes, strategy or network settings."""
    from runtime.warmup import warm_up_telling
    from world.engine import simulate_trial

    return warm_up_telling(lambda: run_ideal(s.replace(trials=1, duration=s.dt)), (simulate_trial,),
                           "the ideal engine", log)


def run_ideal_mission(s: Scenario, out_dir: Path, progress: bool = True, picture: bool = True,
                      snapshot_format: str = "png", animation: Path | None = None,
                      animation_ticks: int | None = None, recording: Path | None = None) -> dict[str, Any]:
    """Run all trials of ``s``, writing config, per-trial rows, summary and snapshot to out_dir
    (trial 0's animation to ``animation``, and its MCAP file to ``recording``).

    Interrupted (Ctrl-C) or failed, the folder keeps its rows and summary.json says so.
    """
    chunk = chunk_trials(s)
    load_ideal_engine(s)  # before the progress bar: a first run says so while it compiles
    if recording is not None:  # first: a long mission's file is there to open while it runs
        record_ideal_trial(s, recording)
    with ResultWriter(out_dir, s, "ideal", COUNTER_NAMES) as writer:
        with tqdm(total=s.trials, desc=f"{s.strategy} ideal", unit="trial", file=sys.stderr,
                  disable=not progress, leave=False) as bar:
            for first in range(0, s.trials, chunk):
                count = min(chunk, s.trials - first)
                result = run_ideal(s.replace(trials=count), first_trial=first)
                for k in range(count):
                    writer.add_trial({
                        "trial": first + k,
                        "observation": float(result.observation[k]),
                        "coverage": float(result.coverage[k]),
                        **{name: int(result.messages[name][k]) for name in COUNTER_NAMES},
                    })
                bar.update(count)
        summary = writer.finish({"messages": dict(writer.totals), "out": str(out_dir)})
    if picture:
        snapshot(s, out_dir / f"snapshot.{snapshot_format}", upto=snapshot_steps(s))
    if animation is not None:
        # Only the ticks shown are simulated (counter-based draws: the same first ticks).
        ticks = s.steps if animation_ticks is None else min(s.steps, animation_ticks)
        one = run_ideal(s.replace(trials=1, duration=ticks * s.dt), record=True)
        animate(s, animation, one.robot_positions[0], one.target_positions[0], engine="ideal", ticks=ticks)
    return summary
