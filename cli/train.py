"""``launch.py train``: learn a shared policy on the ideal engine's worlds (learn.train, docs/rl.md).

    python launch.py train --out runs/es --robots 6 --targets 6 --duration 200 --loss 0.3

Writes OUT/policy.npz (the policy file agents take: ``launch.py --policy OUT/policy.npz``),
OUT/checkpoint.npz (after every iteration; ``--resume`` continues from it), OUT/curve.csv and
OUT/learning_curve.png, and prints a one-line JSON summary. Bad settings: one line, exit 2.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path

from cli.parsing import OneLineParser, add_version, fail, folder
from world.config import ConfigError, scenario_from_dict

SCENARIO = {"robots": int, "targets": int, "duration": float, "dt": float, "seed": int,
            "sensing_radius": float, "comm_radius": float, "memory": int}
TRAIN_FIELDS = ("iterations", "population", "episodes", "hidden", "activation", "sigma", "learning_rate",
                "max_targets", "max_neighbours", "seed")
NETWORK = {"loss": float, "latency": float, "jitter": float, "command_loss": float}


def parser() -> OneLineParser:
    """The flags of ``launch.py train``."""
    p = OneLineParser(prog="launch.py train", description=__doc__.splitlines()[0])
    p.add_argument("--out", type=folder, required=True, help="folder for the policy, checkpoint and curve")
    p.add_argument("--config", type=Path, help="TOML or JSON file of scenario fields (docs/config.md)")
    for name, kind in {**SCENARIO, **NETWORK}.items():
        p.add_argument("--" + name.replace("_", "-"), type=kind, help=f"scenario's {name} (docs/config.md)")
    p.add_argument("--extrapolate", action="store_true", default=None, help="scenario's extrapolate")
    p.add_argument("--iterations", type=int, default=50, help="ES iterations (default 50)")
    p.add_argument("--population", type=int, default=8, help="antithetic pairs per iteration (default 8)")
    p.add_argument("--episodes", type=int, default=2, help="trials each candidate is scored on (default 2)")
    p.add_argument("--hidden", default="16", help="hidden layer widths, comma-separated (default 16)")
    p.add_argument("--activation", default="tanh", help="tanh (default) or relu")
    p.add_argument("--sigma", type=float, default=0.1, help="perturbation scale (default 0.1)")
    p.add_argument("--learning-rate", type=float, default=0.05, help="Adam step (default 0.05)")
    p.add_argument("--max-targets", type=int, help="target slots of the observation (default min(m, 4))")
    p.add_argument("--max-neighbours", type=int, help="neighbour slots (default min(n - 1, 4))")
    p.add_argument("--train-seed", type=int, default=0, help="the learner's own seed (default 0)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.npz")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_version(p)
    return p


def main(argv: list[str]) -> int:
    """Train; exit 0, or 2 with one line on bad settings."""
    args = parser().parse_args(argv)
    from cli.config_file import load_config_file
    from learn.train import TrainConfig, curve_rows, learning_curve_figure, train

    data = load_config_file(args.config, "launch.py train")[0] if args.config else {}
    for name in SCENARIO:
        if getattr(args, name) is not None:
            data[name] = getattr(args, name)
    if args.extrapolate:
        data["extrapolate"] = True
    network = dict(data.get("network") or {})
    for name in NETWORK:
        if getattr(args, name) is not None:
            network[name] = getattr(args, name)
    if network:
        data["network"] = network
    try:
        hidden = tuple(int(h) for h in args.hidden.split(","))
    except ValueError:
        fail(f"--hidden takes layer widths separated by commas, got {args.hidden!r}", "launch.py train")
    try:
        scenario = scenario_from_dict(data)
    except ConfigError as exc:
        fail(str(exc), "launch.py train")
    try:
        config = TrainConfig(iterations=args.iterations, population=args.population, episodes=args.episodes,
                             hidden=hidden, activation=args.activation, sigma=args.sigma,
                             learning_rate=args.learning_rate, max_targets=args.max_targets,
                             max_neighbours=args.max_neighbours, seed=args.train_seed)
        start = time.perf_counter()
        policy, curve = train(scenario, config, args.out, resume=args.resume, progress=not args.no_progress)
    except ConfigError as exc:
        message = str(exc)
        field = message.split(" ", 1)[0]
        flag = {"seed": "--train-seed"}.get(field, "--" + field.replace("_", "-")) if field in TRAIN_FIELDS else field
        fail(flag + message[len(field):], "launch.py train")
    seconds = time.perf_counter() - start
    with open(args.out / "curve.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["iteration", "centre", "population"])
        writer.writeheader()
        writer.writerows(curve_rows(curve))
    learning_curve_figure(curve, args.out / "learning_curve.png")
    print(json.dumps({"policy": str(args.out / "policy.npz"), "iterations": int(len(curve.iteration)),
                      "first_centre": float(curve.centre[0]), "last_centre": float(curve.centre[-1]),
                      "seconds": round(seconds, 2)}), file=sys.stdout)
    return 0
