"""The real-network section's numbers, from the stored runs and their predictions.

Per (n, layout, scale) *cell*: the prediction runs' trials pooled (saturated runs left out),
the effect the model has to explain (real - perfect network, paired per trial) and each
model's prediction error (real - model, paired), judged against +-MARGIN pp with
metrics.stats.equivalence; the trials it would take for the error's 95 % CI to be narrower
than the effect. Per (n, layout, repeat): the first time scale that breaks the protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from experiments.study.wall_predict import MODELS, cell_key, is_wall_run, predictions
from metrics.stats import VERDICTS, Equivalence, equivalence, mean_ci95, t_quantile_975

SATURATED = 0.9  # a run with >= 90 % of commands missing: the robots barely move, any model "predicts" it
# pp: a prediction error inside +-3 pp is equivalent (REPRODUCTION.md's "same"); the study's +-2 pp needs
# more trials per cell than the wall-clock budget allows at the real runs' spread (trials_for_margin)
MARGIN = 3.0
PROTOCOL_LIMIT = 0.01  # kept while < 1 % of responses are late and < 1 % of commands missing
MAX_TRIALS = 100_000


def wall_runs(study) -> list[dict[str, Any]]:
    """The study's wall-clock runs of this version (older files are left out)."""
    return [r for r in study.wall if is_wall_run(r)]


def saturated(run: dict[str, Any]) -> bool:
    return run["missing_commands"] >= SATURATED


def keeps_protocol(run: dict[str, Any]) -> bool:
    return run["late_responses"] < PROTOCOL_LIMIT and run["missing_commands"] < PROTOCOL_LIMIT


def trials_needed(errors: np.ndarray, effect: float) -> int | None:
    """Fewest trials for which the 95 % CI half-width of errors with this spread would be
    below |effect| (None: no effect to explain, or no spread measured)."""
    if errors.size < 2 or not abs(effect) > 0:
        return None
    sd = float(np.std(errors, ddof=1))
    if sd == 0.0:
        return 2
    n = 2
    while n <= MAX_TRIALS:
        if t_quantile_975(n - 1) * sd / math.sqrt(n) < abs(effect):
            return n
        n = max(n + 1, int(n * 1.05))
    return None


def trials_for_margin(errors: np.ndarray, margin: float) -> int | None:
    """Fewest trials for which a zero-mean error with this spread would be judged equivalent
    at +-margin (90 % CI half-width below the margin)."""
    from metrics.stats import t_quantile_95

    if errors.size < 2:
        return None
    sd = float(np.std(errors, ddof=1))
    n = 2
    while n <= MAX_TRIALS:
        if t_quantile_95(n - 1) * sd / math.sqrt(n) < margin:
            return n
        n = max(n + 1, int(n * 1.05))
    return None


@dataclass
class Cell:
    """One (n, layout, scale): its calibration and the pooled trials of its prediction runs."""

    robots: int
    layout: str
    scale: int
    calibration: dict[str, Any] | None
    counted: list[dict[str, Any]]  # prediction runs with their predictions, not saturated
    left_out: list[dict[str, Any]]  # saturated prediction runs
    real: np.ndarray
    virtual: np.ndarray
    model: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def trials(self) -> int:
        return int(self.real.size)

    @property
    def effect(self) -> tuple[float, float]:
        """real - perfect network: what the model has to explain (mean, 95 % CI half-width)."""
        return mean_ci95(self.real - self.virtual) if self.trials else (math.nan, math.nan)

    @property
    def discriminating(self) -> bool:
        """The real network differs significantly from the perfect one: only then can a model's
        prediction be told from the perfect network's."""
        mean, half = self.effect
        return not math.isnan(half) and abs(mean) > half

    def error(self, kind: str) -> Equivalence | None:
        """real - model, judged at +-MARGIN (None without that model's predictions)."""
        if kind not in self.model or not self.trials:
            return None
        return equivalence(self.real - self.model[kind], MARGIN)

    def narrower(self, kind: str) -> bool | None:
        """Whether the prediction error's 95 % CI is narrower than the effect it explains."""
        e = self.error(kind)
        if e is None or math.isnan(e.half95):
            return None
        return e.half95 < abs(self.effect[0])

    def needed(self, kind: str) -> int | None:
        if kind not in self.model:
            return None
        return trials_needed(self.real - self.model[kind], self.effect[0])


def cells(study) -> list[Cell]:
    """Every (n, layout, scale) with stored prediction runs, with their predictions."""
    runs = wall_runs(study)
    if not runs:
        return []
    predicted = predictions(study.out, runs)
    out = []
    for key in sorted({cell_key(r) for r in runs}):
        mine = sorted((r for r in runs if cell_key(r) == key), key=lambda r: r["repeat"])
        calibration = next((r for r in mine if r["role"] == "calibration"), None)
        chosen = [r for r in mine if r["role"] == "prediction" and "calibration" in predicted.get(r["name"], {})]
        counted = [r for r in chosen if not saturated(r)]
        left_out = [r for r in chosen if saturated(r)]

        def pooled(name: str, runs=counted) -> np.ndarray:
            parts = []
            for r in runs:
                values = r["observation_real"] if name == "real" else predicted[r["name"]].get(name)
                if values is None:
                    return np.zeros(0)
                parts.append(np.asarray(values, dtype=float))
            return np.concatenate(parts) if parts else np.zeros(0)

        cell = Cell(*key, calibration=calibration, counted=counted, left_out=left_out,
                    real=pooled("real"), virtual=pooled("virtual"))
        for kind in MODELS:
            values = pooled(kind)
            if counted and values.size == cell.trials:
                cell.model[kind] = values
        if counted or left_out:
            out.append(cell)
    return out


def run_differences(study, run: dict[str, Any]) -> dict[str, tuple[float, float]]:
    """One run's real - perfect network ("virtual") and real - model (each kind it has),
    paired per trial: mean and 95 % CI half-width."""
    entry = predictions(study.out, wall_runs(study)).get(run["name"], {})
    real = np.asarray(run["observation_real"], dtype=float)
    return {k: mean_ci95(real - np.asarray(entry[k], dtype=float)) for k in ("virtual", *MODELS) if k in entry}


@dataclass(frozen=True)
class Summary:
    """One model over the cells that can tell it from the perfect network."""

    kind: str
    cells: int
    verdicts: dict[str, int]  # verdict -> cells
    narrower: int  # cells whose error CI is narrower than the effect
    mean_abs_error: float  # mean over cells of |mean real - model|, pp
    pooled: Equivalence | None  # real - model over every counted trial of those cells


def summaries(all_cells: list[Cell]) -> dict[str, Summary]:
    """Per model kind present: its verdicts over the discriminating cells."""
    judged = [c for c in all_cells if c.discriminating]
    out = {}
    for kind in MODELS:
        mine = [c for c in judged if kind in c.model]
        if not mine:
            continue
        errors = [c.error(kind) for c in mine]
        verdicts = {v: sum(e.verdict == v for e in errors) for v in VERDICTS}
        pooled = np.concatenate([c.real - c.model[kind] for c in mine])
        out[kind] = Summary(kind, len(mine), verdicts, sum(bool(c.narrower(kind)) for c in mine),
                            float(np.mean([abs(e.mean) for e in errors])), equivalence(pooled, MARGIN))
    return out


@dataclass(frozen=True)
class Break:
    """Where one repeat of one (n, layout) first breaks the protocol."""

    robots: int
    layout: str
    repeat: int
    seed: int
    scales: tuple[int, ...]  # the scales this repeat ran, in order
    first: int | None  # the first scale that breaks it (None: none of them)
    kept_above: tuple[int, ...]  # scales above ``first`` where it is kept again


def breaks(study) -> list[Break]:
    """The break scale of every (n, layout, repeat) that ran."""
    runs = wall_runs(study)
    out = []
    for n, layout, repeat in sorted({(r["robots"], r["layout"], r["repeat"]) for r in runs}):
        mine = sorted((r for r in runs if (r["robots"], r["layout"], r["repeat"]) == (n, layout, repeat)),
                      key=lambda r: r["scale"])
        broken = [r["scale"] for r in mine if not keeps_protocol(r)]
        first = broken[0] if broken else None
        kept_above = tuple(r["scale"] for r in mine if first is not None and r["scale"] > first and keeps_protocol(r))
        out.append(Break(n, layout, repeat, mine[0]["seed"], tuple(r["scale"] for r in mine), first, kept_above))
    return out


def break_label(b: Break) -> str:
    """'x20', or 'none up to x500'."""
    return f"x{b.first}" if b.first is not None else f"none up to x{b.scales[-1]}"
