"""A-CMOMMT with and without predictive tracking, and against Parker's Local baseline (issue 19).

    python -m bench.predictive_tracking [--trials 100] [--seed 2009]

Runs the ideal engine at n = 6 with m = 3 and m = 6 for A-CMOMMT with predictive tracking on and
off and for ``--strategy local``, the same seeds for all, and prints each observation with its
95% CI and the paired per-trial differences (on - off, on - local, off - local) with theirs.
"""

from __future__ import annotations

import argparse

import numpy as np

from metrics.stats import mean_ci95
from world.config import Scenario
from world.engine import run_ideal

SETTINGS = {"acmommt on": {"strategy": "acmommt", "predictive_tracking": True},
            "acmommt off": {"strategy": "acmommt"},
            "local": {"strategy": "local"}}
PAIRS = (("acmommt on", "acmommt off"), ("acmommt on", "local"), ("acmommt off", "local"))


def main(argv: list[str] | None = None) -> None:
    """Print the table (Markdown)."""
    p = argparse.ArgumentParser(prog="python -m bench.predictive_tracking", description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--seed", type=int, default=2009)
    p.add_argument("--robots", type=int, default=6)
    args = p.parse_args(argv)
    print(f"| m | {' | '.join(SETTINGS)} | {' | '.join(f'{a} - {b}' for a, b in PAIRS)} |")
    print("|" + " --- |" * (1 + len(SETTINGS) + len(PAIRS)))
    for m in (3, 6):
        base = Scenario(robots=args.robots, targets=m, trials=args.trials, seed=args.seed)
        obs = {name: run_ideal(base.replace(**changes), coverage=False).observation
               for name, changes in SETTINGS.items()}
        cells = ["{:.2f} +- {:.2f}".format(*mean_ci95(obs[name])) for name in SETTINGS]
        cells += ["{:+.2f} +- {:.2f}".format(*mean_ci95(np.asarray(obs[a]) - np.asarray(obs[b]))) for a, b in PAIRS]
        print(f"| {m} | {' | '.join(cells)} |")


if __name__ == "__main__":
    main()
