"""A networked mission as the broker serves it (what ``launch.py broker`` does), written to its
run folder as it runs: open the Zenoh router, run the broker (runtime.broker) for the agents
that join, write the same folder as an ideal mission (experiments.missions) with the message
statistics and what failed as extra columns. With ``events`` it also prints JSON lines
(listening, started, progress, trial, failure, summary) for the process that supervises it
(runtime.local).

A networked run tells the truth about its robots: ``status`` is ``ok`` (none failed),
``degraded`` (some failed: ``status_reason`` names them) or ``failed`` (a trial ended with no
robot left: the mission stopped there and its command exits non-zero), and ``deterministic``
is false when a failure, a wall-clock event, shaped the run.

Its own module so that an ideal mission does not import the broker and Zenoh.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from experiments.missions import animate, peak_memory_mib, snapshot_steps, snapshot_title
from experiments.results import COMPLETE, DEGRADED, FAILED, ResultWriter
from runtime import wire
from runtime.broker import DEFAULT_DEADLINE_S, OUTCOME_COLUMNS, STAT_NAMES, Broker, id_ranges, save_records
from runtime.transport import open_session, router_config
from world.config import Scenario


def reply_delays(samples: list[tuple[int, float]]) -> dict[str, Any]:
    """The wall clock's measured answer times (Broker.reply_delays: (trial, wall seconds)) as
    their count and 0, 1, ..., 100 % quantiles, over all trials and over the trials after the
    first (whose first tick also pays the agents' start-up)."""
    import numpy as np

    def summary(values: list[float]) -> dict[str, Any]:
        if not values:
            return {"samples": 0, "quantiles_s": []}
        return {"samples": len(values),
                "quantiles_s": np.quantile(np.asarray(values), np.linspace(0.0, 1.0, 101)).tolist()}

    return {**summary([d for _, d in samples]),
            "after_first_trial": summary([d for trial, d in samples if trial > 0])}


class BrokerEvents:
    """JSON lines on stdout for a supervising process (``--events``), progress at <= 10/s."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self._last = 0.0

    def emit(self, event: str, **data: Any) -> None:
        if self.enabled:
                print(json.dumps({"event": event, **data}), flush=True)

    def progress(self, trial: int, tick: int, steps: int) -> None:
        now = time.monotonic()
        if self.enabled and (now - self._last >= 0.1 or tick == steps):
            self._last = now
            self.emit("progress", trial=trial, tick=tick, steps=steps)


async def serve_networked_mission(scenario: Scenario, listen: list[str], run: str, out_dir, *,
                                  clock: str = "virtual", time_scale: float = 1.0,
                                  join_timeout: float = 30.0, step_timeout: float = DEFAULT_DEADLINE_S,
                                  events: bool = False, progress: bool = True, picture: bool = True,
                                  record_path=None, record_trials: int = 1,
                                  zenoh_config: str | None = None,
                                  security: dict[str, Any] | None = None,
                                  roster: dict[str, tuple[int, ...] | None] | None = None,
                                  launched_by: dict[str, Any] | None = None,
                                  snapshot_format: str = "png", animation: Path | None = None,
                                  animation_ticks: int | None = None) -> dict[str, Any]:
    """Open the router, run the mission for the agents that join, write the run folder (and
    trial 0's animation to ``animation``).

    The folder gets what the ideal engine's gets (config.json, trials.csv row by row,
    summary.json, snapshot of trial 0, drawn from the networked trajectories) with the
    message statistics as extra columns; a failed or cancelled run's summary.json says so.
    ``launched_by`` (from launch.py's own mission): the user's ``command`` and the
    ``agents_per_process`` it chose, recorded instead of this process's command line.
    Returns the summary.
    """
    out_dir = Path(out_dir)
    emitter = BrokerEvents(events)
    launched_by = launched_by or {}
    extra_config = {"clock": clock, "time_scale": time_scale, "listen": listen, "run_id": run,
                    "wire_schema": wire.SCHEMA_VERSION}
    if launched_by.get("agents_per_process") is not None:
        extra_config["agents_per_process"] = launched_by["agents_per_process"]
    opened = time.perf_counter()
    timing: dict[str, float] = {}
    bar = None
    recording = None
    if record_path is not None and Path(record_path).suffix == ".mcap":
        from runtime.recording import Recording
        from world.config import scenario_to_dict

        recording = Recording(record_path, scenario, engine=f"networked, {clock} clock",
                              config=scenario_to_dict(scenario))
    with ResultWriter(out_dir, scenario, "networked", STAT_NAMES, extra_columns=OUTCOME_COLUMNS,
                      extra_config=extra_config,
                      command=launched_by.get("command")) as writer:

        def on_event(name: str, data: Any) -> None:
            if name == "tick":
                trial, tick, steps = data
                bar.update(1)
                emitter.progress(trial, tick, steps)
            elif name == "started":
                timing["join_s"] = time.perf_counter() - opened
                timing["first_tick_wall"] = time.time()
                emitter.emit("started")
            elif name == "trial":
                row = data.row()
                writer.add_trial(row)
                emitter.emit("trial", row=row)
            elif name == "failure":
                emitter.emit("failure", **data)

        session = open_session(router_config(listen, extra=security, config_file=zenoh_config))
        bar = tqdm(total=scenario.trials * scenario.steps, desc=f"{scenario.strategy} networked",
                   unit="tick", file=sys.stderr, disable=not progress or events, leave=False)
        try:
            emitter.emit("listening", endpoints=listen, run=run)
            broker = Broker(session, scenario, run, clock=clock, time_scale=time_scale,
                            join_timeout=join_timeout, step_timeout=step_timeout,
                            record_trials=max(record_trials, 1 if (picture or animation) else 0), on_event=on_event,
                            roster=roster, recording=recording)
            started = time.perf_counter()
            try:
                records = await broker.run()
            finally:
                bar.close()
            run_s = sum(r.wall_seconds for r in records)
        finally:
            session.close()
            if recording is not None:
                recording.close()
        ticks = scenario.trials * scenario.steps
        totals = {name: int(sum(int(r.counters[k]) for r in records)) for k, name in enumerate(STAT_NAMES)}
        totals["invalid"] = broker.invalid_total  # = sum of invalid_reasons (rows count per trial)
        timing.update({
            "mission_s": run_s,
            "ticks_per_s": ticks / run_s if run_s > 0 else math.nan,
            "wire_messages_per_s": (totals["wire_received"] + totals["wire_sent"]) / run_s if run_s > 0 else math.nan,
            "broker_total_s": time.perf_counter() - started,
            "broker_peak_rss_mib": peak_memory_mib(),
        })
        status, status_reason = outcome(records, broker.failures, broker.abort_reason)
        summary = writer.finish({
            "status_reason": status_reason,
            **({"error": status_reason} if status == FAILED else {}),
            "robots_failed": len({f["robot"] for f in broker.failures if f["reason"] != "resumed"}),
            "messages": totals,
            "invalid_reasons": dict(broker.invalid_reasons),
            "failures": broker.failures,  # robot, reason, detail, trial, tick, time, wall_time
            "deadline_s": broker.step_timeout,
            "first_deadline_s": broker.first_deadline,
            "clock": clock,
            "time_scale": time_scale,
            # Reproducible from seed and configuration only if no wall-clock event shaped it: a
            # robot failed at a moment set by a deadline or a disconnection is such an event.
            "deterministic": clock == "virtual" and not broker.failures,
            "nodes": len(broker.nodes),
            "timing": timing,
            **({"reply_delays": reply_delays(broker.reply_delays)} if clock == "wall" else {}),
            "out": str(out_dir),
        }, status=status)
    if record_path is not None and recording is None:
        save_records(record_path, records)
    if picture and records and records[0].robot_positions is not None:
        from experiments.plots import plot_snapshot  # matplotlib: only when drawing

        s = scenario
        # A mission stopped early (no robot left) has fewer ticks to show: what there was.
        upto = min(snapshot_steps(s), records[0].robot_positions.shape[0] - 1)
        plot_snapshot(out_dir / f"snapshot.{snapshot_format}", records[0].robot_positions,
                      records[0].target_positions, s.sensing_radius, s.arena_size, upto=upto,
                      title=snapshot_title(s, upto, engine=f"networked, {clock} clock"))
    if animation is not None and records and records[0].robot_positions is not None:
        shown = records[0].robot_positions.shape[0] - 1  # fewer when the mission stopped early
        animate(scenario, animation, records[0].robot_positions, records[0].target_positions,
                engine=f"networked, {clock} clock",
                ticks=shown if animation_ticks is None else min(animation_ticks, shown),
                failures=broker.failures)
    emitter.emit("summary", summary=summary)
    return summary


def outcome(records, failures: list[dict[str, Any]], abort_reason: str | None) -> tuple[str, str]:
    """(status, one line): "complete"; "degraded" with the robots that failed; "failed" when a
    trial ended with no robot left (``abort_reason`` when the broker stopped the mission for it)."""
    dead = [r for r in records if r.failed]
    if dead:
        return FAILED, abort_reason or (f"every robot was failed at the end of trial "
                                        f"{dead[0].trial}: " + _who(dead[0].failures or failures))
    if failures:
        return DEGRADED, _who(failures)
    return COMPLETE, "no robot failed"


def _who(failures: list[dict[str, Any]]) -> str:
    """Failed robots grouped by reason, with the first trial and tick of each reason."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for f in failures:
        if f["reason"] != "resumed":
            groups.setdefault(f["reason"], []).append(f)
    return "; ".join(f"robot(s) {id_ranges({f['robot'] for f in events})} {reason} (first at trial "
                     f"{events[0]['trial']} tick {events[0]['tick']}: {events[0]['detail']})"
                     for reason, events in groups.items())
