"""``launch.py evaluate``: learned policies against the scripted strategies on held-out trials.

    python launch.py evaluate runs/es/policy.npz [OTHER.npz ...] --trials 20 --duration 200

Runs every policy and strategy on the same trials (from --first-trial on, which training
never used) at each network setting of --networks, and prints a Markdown table per setting:
each contender's mean eq. 1 with its 95 % CI, and each policy's paired difference against the
others. Settings: perfect, loss0.3 (independent loss 0.3), latency-memory (latency 0.3 s,
jitter 0.4 s, memory 3 with extrapolation: responses arrive late and are remembered).
"""

from __future__ import annotations

import json
from pathlib import Path

from cli.parsing import OneLineParser, fail
from cli.train import SCENARIO
from metrics.stats import mean_ci95
from world.config import STRATEGIES, ConfigError, scenario_from_dict

SETTINGS = {
    "perfect": {},
    "loss0.3": {"network": {"loss": 0.3}},
    "latency-memory": {"network": {"latency": 0.3, "jitter": 0.4}, "memory": 3, "extrapolate": True},
}


def parser() -> OneLineParser:
    """The flags of ``launch.py evaluate``."""
    p = OneLineParser(prog="launch.py evaluate", description=__doc__.splitlines()[0])
    p.add_argument("policies", nargs="+", type=Path, help="policy files (.npz from launch.py train)")
    for name, kind in SCENARIO.items():
        p.add_argument("--" + name.replace("_", "-"), type=kind, help=f"scenario's {name}")
    p.add_argument("--trials", type=int, default=20, help="held-out trials (default 20)")
    p.add_argument("--first-trial", type=int, default=100_000, help="first held-out trial (default 100000)")
    p.add_argument("--strategies", default="ldrt,apf,acmommt", help="comma-separated (default ldrt,apf,acmommt)")
    p.add_argument("--networks", default=",".join(SETTINGS), help=f"comma-separated of {', '.join(SETTINGS)}")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    return p


def main(argv: list[str]) -> int:
    """Evaluate; exit 0, or 2 with one line on bad settings."""
    args = parser().parse_args(argv)
    from learn.evaluate import evaluate
    from swarm.policy import PolicyError, load_policy

    prog = "launch.py evaluate"
    strategies = tuple(args.strategies.split(","))
    if any(s not in STRATEGIES for s in strategies):
        fail(f"--strategies takes names among {', '.join(STRATEGIES)}, got {args.strategies!r}", prog)
    networks = args.networks.split(",")
    if any(n not in SETTINGS for n in networks):
        fail(f"--networks takes names among {', '.join(SETTINGS)}, got {args.networks!r}", prog)
    if args.trials < 2 or args.first_trial < 0:
        fail(f"--trials must be >= 2 and --first-trial >= 0, got {args.trials} and {args.first_trial}", prog)
    try:
        policies = {p.stem if p.stem != "policy" else p.parent.name: load_policy(p) for p in args.policies}
    except PolicyError as exc:
        fail(str(exc), prog)
    base = {name: getattr(args, name) for name in SCENARIO if getattr(args, name) is not None}
    results = {}
    for network in networks:
        try:
            s = scenario_from_dict({**base, **SETTINGS[network]})
            results[network] = evaluate(s, policies, strategies, args.trials, args.first_trial)
        except ConfigError as exc:
            fail(str(exc), prog)
    if args.json:
        print(json.dumps({n: {"scores": {k: v.tolist() for k, v in r["scores"].items()},
                              "differences": r["differences"]} for n, r in results.items()}))
        return 0
    for network, r in results.items():
        print(f"\n{network}: mean observation (eq. 1, %) over {args.trials} held-out trials, 95 % CI\n")
        print("| contender | observation |")
        print("| --- | --- |")
        for name, values in r["scores"].items():
            mean, h = mean_ci95(100.0 * values)
            print(f"| {name} | {mean:.1f} +- {h:.1f} |")
        print("\n| paired difference | percentage points |")
        print("| --- | --- |")
        for label, (mean, h) in r["differences"].items():
            print(f"| {label} | {mean:+.1f} +- {h:.1f} |")
    return 0
