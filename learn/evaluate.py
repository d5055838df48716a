"""A learned policy against the scripted strategies on held-out trials, paired, with CIs.

Every contender runs the same trials (trial numbers from ``first_trial`` on, which the learner
never saw: learn.train uses trials 0 .. iterations x episodes - 1 of its seed), so the
comparison is paired: per trial, the policy's mean eq. 1 minus the strategy's, with a 95 % CI
of the mean difference (metrics.stats.mean_ci95). The strategies run on run_ideal, the policy on
learn.batch: the same engine.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from learn.train import policy_score
from metrics.stats import mean_ci95
from swarm.policy import Policy
from world.config import Scenario
from world.engine import run_ideal


def evaluate(s: Scenario, policies: dict[str, Policy], strategies: tuple[str, ...], trials: int,
             first_trial: int) -> dict[str, Any]:
    """{name: per-trial mean eq. 1 (float[trials])} for each policy and strategy on s's network,
    and the paired differences policy - strategy as (mean, CI half-width) in percentage points."""
    held = np.arange(first_trial, first_trial + trials)
    scores = {name: policy_score(s, p, held) for name, p in policies.items()}
    for strategy in strategies:
        r = run_ideal(s.replace(strategy=strategy, trials=trials), first_trial=first_trial, coverage=False)
        scores[strategy] = r.observation / 100.0
    differences = {}
    for name in policies:
        for other in scores:
            if other != name:
                mean, half = mean_ci95(100.0 * (scores[name] - scores[other]))
                differences[f"{name} - {other}"] = (mean, half)
    return {"scores": scores, "differences": differences}
