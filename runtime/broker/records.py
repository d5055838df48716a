"""What the broker records: message statistics, one trial's results, and their files."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from world.network import COUNTER_NAMES

# Message statistics: the ideal engine's counters first (same meaning, same order), then
# what only real messaging has (docs/protocol.md, "Message statistics").
OUT_OF_RANGE, REQUESTS_DELIVERED, RESPONSES_DELIVERED = range(len(COUNTER_NAMES), len(COUNTER_NAMES) + 3)
STAT_NAMES = COUNTER_NAMES + (
    "requests_out_of_range",  # (sender, robot) pairs beyond cr: no delivery attempted
    "requests_delivered",  # handed to the receiver (on time or late)
    "responses_delivered",  # handed to the requester by its decision point
    "requests_sent",  # request entries accepted from robots
    "commands_applied",
    "commands_late",  # command entries after their tick ended or from a failed robot: not applied
    "commands_missing",  # wall clock: a live robot's command not in by the tick's end (zero force)
    "requests_expired",  # wall clock: a request whose tick ended (or receiver failed) before it arrived
    "stale_entries",  # request/response entries after their step, or from a failed robot: dropped
    "invalid",  # messages, or single entries, dropped by validation (reasons in invalid_reasons)
    "wire_received",  # Zenoh samples taken in (all keys)
    "wire_sent",  # Zenoh samples published
)
STAT_INDEX = {name: k for k, name in enumerate(STAT_NAMES)}
OUTCOME_COLUMNS = ("ticks", "robots_failed", "robots_live_at_end", "failures")
"""Columns of a networked trial row after the message statistics: what failed."""


@dataclass
class TrialRecord:
    """What one trial produced (series per state after each tick, like the ideal engine)."""

    trial: int
    observation_series: np.ndarray  # float[steps], fraction
    coverage_series: np.ndarray  # float[steps], fraction
    counters: np.ndarray  # int64[len(STAT_NAMES)]
    robot_positions: np.ndarray | None  # float[ticks+1, n, 2] when recorded
    target_positions: np.ndarray | None  # float[ticks+1, m, 2] when recorded
    wall_seconds: float
    ticks: int = 0  # ticks run: the scenario's steps, fewer if the mission was cut short
    failures: list[dict[str, Any]] = field(default_factory=list)  # this trial's failure events
    robots_failed: int = 0  # robots that were failed at some moment of the trial
    robots_live_at_end: int = 0  # 0: the trial failed (no robot was left)

    @property
    def failed(self) -> bool:
        """Every robot was failed when the trial ended: nothing was tracking any more."""
        return self.robots_live_at_end == 0

    @property
    def observation(self) -> float:
        """Percent, mean over the states (eq. 1 / m)."""
        return 100.0 * float(self.observation_series.mean())

    @property
    def coverage(self) -> float:
        """Percent, mean over the states (eq. 2)."""
        return 100.0 * float(self.coverage_series.mean())

    def row(self) -> dict[str, Any]:
        """One results row: trial, observation, coverage, every message statistic, and what
        failed (``failures``: ``robot@tick:reason`` events joined by ``;``)."""
        return {"trial": self.trial, "observation": self.observation, "coverage": self.coverage,
                **{name: int(self.counters[k]) for k, name in enumerate(STAT_NAMES)},
                **{name: getattr(self, name) for name in OUTCOME_COLUMNS[:-1]},
                "failures": ";".join(f"{f['robot']}@{f['tick']}:{f['reason']}" for f in self.failures)}


def save_records(path, records: list[TrialRecord]) -> None:
    """Every recorded trial's series, counters and trajectories in one .npz (for comparisons)."""
    arrays: dict[str, np.ndarray] = {"stat_names": np.array(STAT_NAMES)}
    for r in records:
        arrays[f"t{r.trial}_observation_series"] = r.observation_series
        arrays[f"t{r.trial}_coverage_series"] = r.coverage_series
        arrays[f"t{r.trial}_counters"] = r.counters
        if r.robot_positions is not None:
            arrays[f"t{r.trial}_robot_positions"] = r.robot_positions
            arrays[f"t{r.trial}_target_positions"] = r.target_positions
    np.savez(path, **arrays)



def id_ranges(ids) -> str:
    """Compact robot-id list: [0, 1, 2, 5] -> '0-2, 5'."""
    ids = sorted(ids)
    if not ids:
        return "none"
    parts, first, last = [], ids[0], ids[0]
    for r in ids[1:]:
        if r == last + 1:
            last = r
            continue
        parts.append(f"{first}-{last}" if last > first else f"{first}")
        first = last = r
    parts.append(f"{first}-{last}" if last > first else f"{first}")
    return ", ".join(parts)

