"""The soft radio against the disc, at the same memory."""

from __future__ import annotations

from experiments.plots import strategy_label
from experiments.study.findings.text import _e
from experiments.study.results import Study, point
from experiments.study.sets import SIZES

RADIO_VARIANTS = (("disc", 3.0, 0, "disc"), ("soft", 1.5, 0, "soft w=1.5"), ("soft", 3.0, 0, "soft w=3"),
                  ("soft", 6.0, 0, "soft w=6"), ("disc", 3.0, 3, "disc, K=3"), ("soft", 3.0, 3, "soft w=3, K=3"))


def radio_point(n: int, radio: str, width: float, memory: int) -> dict:
    """A grid point of study-radio.toml."""
    return point(n, network__radio=radio, network__radio_width=width, memory=memory)


def radio_findings(study: Study) -> list[str]:
    """The soft radio against the disc at the same memory."""
    lines = []
    for n in SIZES:
        parts = []
        for strategy in study.strategies("study-radio", moving=True):
            diffs = []
            for radio, width, memory, label in RADIO_VARIANTS:
                if radio == "disc":
                    continue
                e = study.equivalent(("study-radio", strategy, radio_point(n, radio, width, memory)),
                                     ("study-radio", strategy, radio_point(n, "disc", 3.0, memory)))
                diffs.append(f"{label} - disc{', K=3' if memory else ''}: {_e(e)}")
            parts.append(f"{strategy_label(strategy)}: {'; '.join(diffs)}")
        lines.append(f"- n = m = {n}, each strategy at its tuned gains: {'. '.join(parts)}.")
    return lines
