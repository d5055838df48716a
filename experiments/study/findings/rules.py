"""The written-out rules every finding follows (RULES, quoted in STUDY.md), the words of
their verdicts and the significance of a paired difference."""

from __future__ import annotations

import math

from experiments.study.results import MARGIN
from experiments.study.wall_section import WALL_RULE
from metrics.stats import DIFFERENT, EQUIVALENT, INCONCLUSIVE

RULES = f"""\
- **Significant**: a paired difference (same seed and trial numbers, so the same worlds) is
  significant when its 95% CI over the trials (Student t) excludes 0; otherwise a tie.
- **Equivalent, different, inconclusive** (every "recovers", "tolerates", "the same"): a paired
  difference is *equivalent* when its 90% CI lies inside +-{MARGIN:g} pp (two one-sided tests at
  5 %, TOST), *different* when it is not and its 95% CI excludes 0, *inconclusive* otherwise
  (the trials cannot tell). Inconclusive claims are counted as such, never as "the same".
- **Seeds**: the loss map (study-lossmap, 30 trials) and A-CMOMMT's map are on seed 2009 and
  only *choose* (the [tune] protocol: each strategy's cell with the highest observation over
  n = m = 6 and 12); every set at "tuned" gains runs on seed 2010 (100 trials), so what it
  reports was not used to choose. "Tuned" means chosen by that protocol, nothing else.
- **Lead lost at p** (a cell of the loss map): the first loss of the grid at which the
  strategy ahead on the perfect network is no longer significantly ahead.
- **Loss tolerance** of a strategy at its tuned gains: the largest p of the grid such that at
  every p' <= p observation(p') - observation(0) is equivalent to 0; **loss helps** when it is
  significantly above 0.
- **Bursty against independent** loss: at the loss per link and tick each bursty run measured
  (its counters), against the independent curve interpolated there, trial by trial.
- **The latency cliff**: with memory 0, a latency at which every response misses the decision
  gives, trial by trial, exactly the observation of loss 1.
- **Memory K recovers latency L** when memory 0 at L is different from (below) the perfect
  network and memory K at L is equivalent to it; each K is judged on its own (no best of the
  grid, so no selection on the reported trials).
- **Counted once**: configurations with the same per-trial values bit for bit are the same run
  (found by their values); a comparison of two such is structurally zero (0 +- 0) and is left
  out of every effect and count, reported apart.
""" + WALL_RULE

WORDS = {EQUIVALENT: "equivalent", DIFFERENT: "different", INCONCLUSIVE: "inconclusive"}


def significant(mean: float, half: float) -> int:
    """+1 / -1 if the CI lies above / below 0, 0 for a tie (or NaN)."""
    if math.isnan(mean) or math.isnan(half):
        return 0
    return 1 if mean - half > 0 else -1 if mean + half < 0 else 0
