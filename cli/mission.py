"""A mission, the default command: flags (or a --config file) -> a validated Scenario -> a run.

    python launch.py --robots 6 --targets 6 [--engine ideal] [--loss 0.2 ...]
    python launch.py --config runs/RUN/config.json      # rerun a run folder's run

Every value is checked before anything runs (the results folder and the memory the run needs
included): a bad one gets one line on stderr naming what is wrong and what is allowed, and
exit status 2. The networked engine (default) starts a broker and agent processes on loopback
(runtime.local); the ideal engine runs in this process (experiments.missions). Both write a
run folder and print the summary (cli.output). Exit status: 0 done, 1 run error, 2 bad input,
130 interrupted (Ctrl-C or SIGTERM; the folder's summary.json says "interrupted").
"""

from __future__ import annotations

import argparse
import asyncio
import math
import sys
from pathlib import Path
from typing import Any

from cli import COMMANDS
from cli.config_file import load_config_file
from cli.output import print_summary
from cli.parsing import OneLineParser, add_version, fail, folder, memory_limits, stop_on_sigterm
from experiments.results import SNAPSHOT_FORMATS
from world.config import (
    ACMOMMT_WEIGHTS,
    ATTRACTIONS,
    DELAY_MODELS,
    DENSITY_AREAS,
    DYNAMICS,
    RADIOS,
    SEARCH_WALLS,
    STRATEGIES,
    TARGET_SPEEDS,
    ConfigError,
    Scenario,
    check_memory,
    scenario_from_dict,
)

DECISIONS = """\
readings of the paper (docs/decisions.md has the reasons):
  eq. 5   robot forces sum over neighbours, target forces over sensed targets
  eq. 8   repulsion beta*(d-cr) along the unit vector to the neighbour: a push, 0 at cr
  eq. 9   --attraction spring (default): alpha*d towards the target; literal: alpha*(d-sr)
          towards it (a push away inside sr, as printed); sign_flipped: alpha*(sr-d) towards it
  eqs 3-4 densities exclude the robot itself; areas pi*cr^2 and pi*sr^2 (--density-area
          common: both over pi*sr^2, so the weights are plain count ratios)
  search  no target sensed: steer to full speed along a heading from the robot's own stream,
          a new heading every --search-leg seconds; repulsion still acts; --search-wall
          reflect (default): on the boundary a heading pointing out is mirrored back in, as
          targets are; stay: kept until the next leg (the robot waits on the wall)
  targets --target-speed fixed (default, 2 m/s) or uniform in (0, max]
  motion  --dynamics point_mass (default; eqs. 10-11) or unicycle (eqs. 12-14)
  metrics observation = observed targets / m; coverage = union of sensing discs in the
          arena / its area; both averaged over the states after each of the steps
  sr, cr  15 m and 30 m by default (not stated for Figs. 5-8; sr chosen from the SN numbers)
  gains   --alpha 0.2, --beta 0.1 by default: a choice, the paper gives none (REPRODUCTION.md
          maps LDRT and APF over both)
  acmommt Parker's A-CMOMMT: --do1/--do2/--do3/--predictive-tracking-range/--dr1/--dr2 in m
          (default 0.2, 0.4, 1, 1, 1, 2 x sr); --acmommt-weights share (default: 1/(1+c) for a
          target c known neighbours observe) or any (--acmommt-observed-weight once c >= 1);
          the force vector is a desired velocity, 1 = full speed. Parker's baselines:
          --strategy local (no weights), random (always searching)
"""

# Flag -> Scenario field, for error messages in the user's terms.
FLAG_OF_FIELD = {
    "robots": "--robots", "targets": "--targets", "strategy": "--strategy",
    "sensing_radius": "--sensing-radius", "comm_radius": "--comm-radius",
    "duration": "--duration", "dt": "--dt", "seed": "--seed", "trials": "--trials",
    "alpha": "--alpha", "beta": "--beta", "attraction": "--attraction",
    "dynamics": "--dynamics", "density_area": "--density-area", "target_speed": "--target-speed",
    "search_leg": "--search-leg", "search_wall": "--search-wall",
    "arena_size": "--arena-size", "density": "--density", "robot_max_speed": "--robot-max-speed",
    "target_max_speed": "--target-max-speed", "max_turn_rate": "--max-turn-rate",
    "network.loss": "--loss", "network.latency": "--latency", "network.jitter": "--jitter",
    "network.delay_model": "--delay-model", "network.delay_groups": "--delay-groups",
    "network.decision_time": "--decision-time", "network.burst": "--burst",
    "network.radio": "--radio", "network.radio_width": "--radio-width",
    "network.command_loss": "--command-loss", "memory": "--memory", "extrapolate": "--extrapolate",
    "forget_unanswered": "--forget-unanswered",
    "do1": "--do1", "do2": "--do2", "do3": "--do3",
    "predictive_tracking_range": "--predictive-tracking-range", "dr1": "--dr1", "dr2": "--dr2",
    "acmommt_weights": "--acmommt-weights", "acmommt_observed_weight": "--acmommt-observed-weight",
    "predictive_tracking": "--predictive-tracking",
}
ACMOMMT_FIELDS = ("do1", "do2", "do3", "predictive_tracking_range", "dr1", "dr2",
                  "acmommt_weights", "acmommt_observed_weight")


def mission_parser(prog: str = "launch.py", broker: bool = False) -> OneLineParser:
    """The flags of a mission (the default command); the broker takes them too (``broker``:
    the two it refuses, --engine and --agents-per-process, are left out of its help)."""
    p = OneLineParser(
        prog=prog,
        description="Run a multi-robot multi-target tracking mission and print observation and coverage.",
        epilog=DECISIONS + "\nother commands: " + ", ".join(sorted(COMMANDS)) + " (launch.py COMMAND --help)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add = p.add_argument
    add("--config", type=Path,
        help="TOML or JSON file of scenario fields, or a run folder's config.json to rerun that run "
             "(docs/config.md); flags given override it")
    add("--robots", type=int, help="number of robots n (default 6)")
    add("--targets", type=int, help="number of targets m (default 6)")
    add("--strategy", choices=STRATEGIES, help="control law (default ldrt)")
    add("--engine", choices=["networked", "ideal"],
        help=argparse.SUPPRESS if broker else
        "networked (default): a broker and one asyncio agent per robot as processes over Zenoh; "
        "ideal: synchronous, vectorised")
    add("--seed", type=int, help="scenario seed (default 0)")
    add("--trials", type=int, help="independent trials (default 1)")
    add("--duration", type=float, help="mission length in seconds (default 1000)")
    add("--dt", type=float, help="control period in seconds (default 1)")
    add("--sensing-radius", type=float, help="sensing radius sr in m (default 15)")
    add("--comm-radius", type=float, help="communication radius cr in m (default 30)")
    add("--alpha", type=float, help="attraction gain of eq. 9 (default 0.2)")
    add("--beta", type=float, help="repulsion gain of eq. 8 (default 0.1)")
    add("--attraction", choices=ATTRACTIONS, help="reading of eq. 9 (default spring)")
    add("--dynamics", choices=DYNAMICS, help="robot motion model (default point_mass)")
    add("--density-area", choices=DENSITY_AREAS,
        help="LDRT densities over their own discs (pi cr^2, pi sr^2; default own) or one common disc")
    add("--target-speed", choices=TARGET_SPEEDS, help="fixed max speed or uniform in (0, max] (default fixed)")
    add("--search-leg", type=float, help="seconds per random-search heading (default 10)")
    add("--search-wall", choices=SEARCH_WALLS,
        help="search heading pointing out of the arena at the boundary: reflect it (default) or "
             "keep it until the next leg (stay)")
    add("--arena-size", type=float, help="side of the square arena in m (default 100, at most 1e9)")
    add("--density", type=float,
        help="robots per 100 x 100 m instead of --arena-size: the arena grows with --robots to keep "
             "it (the paper's largest swarm is 12: --robots 1000 --density 12 gives a 912.9 m arena)")
    add("--robot-max-speed", type=float, help="v_max of robots in m/s (default 3)")
    add("--target-max-speed", type=float, help="v_max of targets in m/s (default 2)")
    add("--max-turn-rate", type=float, help="unicycle turn-rate cap in rad/s (default pi)")
    add("--do1", type=float, help="A-CMOMMT: robot-target force repulsive below, 0 at do1 m (default 0.2 sr)")
    add("--do2", type=float, help="A-CMOMMT: full attraction from do2 m (default 0.4 sr) ...")
    add("--do3", type=float, help="A-CMOMMT: ... to do3 m (default sr)")
    add("--predictive-tracking-range", type=float,
        help="A-CMOMMT: attraction falls to 0 at this range in m (default sr)")
    add("--dr1", type=float, help="A-CMOMMT: full robot-robot repulsion up to dr1 m (default sr)")
    add("--dr2", type=float, help="A-CMOMMT: robot-robot repulsion 0 from dr2 m (default 2 sr)")
    add("--acmommt-weights", choices=ACMOMMT_WEIGHTS,
        help="A-CMOMMT: weights of targets neighbours observe (default share)")
    add("--predictive-tracking", choices=["on", "off"],
        help="A-CMOMMT: targets known neighbours report observing that the robot does not sense "
             "attract it, at their reporters' mean position (default off; with it the predictive "
             "tracking range defaults to 2 sr)")
    add("--acmommt-observed-weight", type=float,
        help="A-CMOMMT, --acmommt-weights any: weight of a target a neighbour observes (default 0.5)")
    add("--loss", type=float, help="independent loss probability per request/response (default 0)")
    add("--burst", metavar="PGB,PBG[,LG,LB]",
        help="bursty Gilbert-Elliott loss instead of --loss: P(good->bad), P(bad->good) per tick, "
             "loss in good/bad (default 0,1)")
    add("--latency", type=float,
        help="least delay of every request and response, in simulated seconds (default 0)")
    add("--jitter", type=float,
        help="extra delay per message, in seconds, shaped by --delay-model (default 0: every "
             "message takes exactly --latency)")
    add("--delay-model", choices=DELAY_MODELS,
        help="shape of the extra delay: uniform (default): latency + U[0, JITTER), so --latency L "
             "--jitter L is L + U[0, L); exponential: latency + JITTER x Exp(1), minimum L, mean "
             "L + JITTER, unbounded")
    add("--delay-groups", type=int, metavar="G",
        help="with a network.delay_table (--config): 0 (default) a table draw per message; G >= 1 "
             "one draw per tick for each of G groups of robots, shared by all their messages, the "
             "groups as launch.py's agent processes with --agents-per-process ceil(n/G)")
    add("--decision-time", type=float, help="when robots decide, s after tick start (default 0.5)")
    add("--radio", choices=RADIOS,
        help="disc (default): delivery within --comm-radius only; soft: each message received with "
             "probability 1/(1+exp((d-cr)/w)), w = --radio-width")
    add("--radio-width", type=float, help="soft radio: logistic width w in m (default 3)")
    add("--command-loss", type=float,
        help="probability that a robot's command misses its tick (zero force; default 0)")
    add("--memory", type=int, metavar="K",
        help="use a neighbour's last report while at most K ticks old; late responses become "
             "memory (default 0: only this tick's responses)")
    add("--extrapolate", action="store_true", default=None,
        help="advance a remembered neighbour's position by its velocity x age")
    add("--forget-unanswered", action="store_true", default=None,
        help="disc radio, with --memory: drop a remembered neighbour believed within cr that sent "
             "no response for this decision (lost, late, or gone: no ghosts of neighbours that left)")
    add("--clock", choices=["virtual", "wall"],
        help="networked: virtual (default; deterministic, simulated time) or wall (real timers, "
             "time scaled; NOT deterministic)")
    add("--time-scale", type=float,
        help="wall clock: simulated seconds per wall second (default 1)")
    add("--agents-per-process", type=int,
        help=argparse.SUPPRESS if broker else
        "networked: robots driven by each agent process (default 1, but at most 24 agent processes)")
    if not broker:
        add("--policy", type=Path, metavar="FILE",
            help="networked: the robots' agents decide with this learned policy (.npz from launch.py train, "
                 "docs/rl.md) instead of --strategy")
    add("--out", type=folder, help="results folder, new or empty (default a new folder under runs/)")
    add("--overwrite", action="store_true",
        help="--out may hold an earlier run: its files are deleted first")
    add("--json", action="store_true",
        help="print the summary as one JSON object, alone on stdout (the human lines go to stderr)")
    add("--no-progress", action="store_true", help="no progress bar")
    add("--no-snapshot", action="store_true", help="do not draw the trial-0 snapshot")
    add("--animate", type=Path, metavar="PATH",
        help="also write trial 0 as an animation: PATH.gif (through Pillow, always available) or "
             "PATH.mp4 (through ffmpeg, when it is on PATH)")
    add("--view", nargs="?", type=int, const=8000, default=None, metavar="PORT",
        help="networked: also serve a live view of the mission at http://127.0.0.1:PORT/ (default "
             "port 8000; 0: any free port); on a terminal the page keeps the final state until Ctrl-C")
    add("--animate-ticks", type=int, default=200, metavar="N",
        help="ticks the animation shows, from the start (default 200; 10 frames per second)")
    add("--record", type=Path, metavar="FILE.mcap",
        help="also write trial 0 as an MCAP file of ROS 2 messages, tick by tick (poses, sensing "
             "and radio discs, links heard, metrics, failures; opens in Foxglove: docs/recording.md)"
             + ("; FILE.npz instead: every recorded trial's series, counters and trajectories" if broker else ""))
    add("--snapshot-format", choices=SNAPSHOT_FORMATS, default="png",
        help="snapshot.png (default), or a vector snapshot.pdf / snapshot.svg")
    add_version(p)
    return p


def animation_options(args: argparse.Namespace) -> tuple[Path | None, int]:
    """(path, ticks) of --animate/--animate-ticks (exits 2 with one line if unusable)."""
    if args.animate_ticks < 1:
        fail(f"--animate-ticks must be an integer >= 1, got {args.animate_ticks}")
    if args.animate is None:
        return None, args.animate_ticks
    from experiments.animation import AnimationError, check_path  # matplotlib: only when asked

    try:
        check_path(args.animate)
    except AnimationError as exc:
        fail(str(exc))
    return args.animate.resolve(), args.animate_ticks


def record_option(args: argparse.Namespace, suffixes: tuple[str, ...] = (".mcap",)) -> Path | None:
    """The --record path, checked (exits 2 with one line if unusable)."""
    prog = getattr(args, "prog", "launch.py")
    path = args.record
    if path is None:
        return None
    if path.suffix not in suffixes:
        fail(f"--record takes a file name ending in {' or '.join(suffixes)}, got {str(path)!r}", prog)
    parent = path.resolve().parent
    if path.is_dir() or not parent.is_dir():
        fail(f"--record {path}: {'is a folder' if path.is_dir() else f'no folder {parent}'}", prog)
    import os

    if not os.access(parent, os.W_OK):
        fail(f"--record {path}: the folder {parent} is not writable", prog)
    return path.resolve()


def _burst(text: str) -> dict:
    parts = text.split(",")
    if len(parts) not in (2, 4):
        fail(f"--burst takes PGB,PBG or PGB,PBG,LOSS_GOOD,LOSS_BAD (probabilities), got {text!r}")
    try:
        values = [float(v) for v in parts]
    except ValueError:
        fail(f"--burst values must be numbers in [0, 1], got {text!r}")
    keys = ["p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"]
    return dict(zip(keys, values, strict=False))  # two or four values


SCENARIO_FLAGS = ("robots", "targets", "strategy", "seed", "trials", "duration", "dt", "alpha", "beta",
                  "attraction", "dynamics", "density_area", "target_speed", "search_leg", "search_wall",
                  "arena_size", "robot_max_speed", "target_max_speed", "max_turn_rate", "sensing_radius",
                  "comm_radius", "memory", "extrapolate", "forget_unanswered", *ACMOMMT_FIELDS)


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The validated Scenario of the mission flags (exits 2 with one line if invalid).

    With a run folder's config.json, its run options (engine, clock, time scale, agents per
    process) fill the flags that were not given.
    """
    prog = getattr(args, "prog", "launch.py")
    data: dict[str, Any] = {}
    if args.config:
        data, options = load_config_file(args.config, prog)
        for name, value in options.items():
            if getattr(args, name, None) is None:
                setattr(args, name, value)
    if args.density is not None and args.arena_size is not None:
        fail("--density and --arena-size cannot be combined: --density sizes the arena for the "
             "robot count", prog)
    for field in SCENARIO_FLAGS:
        value = getattr(args, field)
        if value is not None:
            data[field] = value
    if args.predictive_tracking is not None:
        data["predictive_tracking"] = args.predictive_tracking == "on"
    # A flag's arena (--density or --arena-size) replaces the file's, whichever way it was given.
    if args.density is not None:
        data.pop("arena_size", None)
        data["density"] = args.density
    elif args.arena_size is not None:
        data.pop("density", None)
    if args.loss is not None and args.burst is not None:
        fail("--loss and --burst cannot be combined: --burst replaces --loss (give the loss in "
             "each state as --burst PGB,PBG,LOSS_GOOD,LOSS_BAD)", prog)
    network = dict(data.get("network") or {})
    for field in ("loss", "latency", "jitter", "delay_model", "delay_groups", "decision_time", "radio",
                  "radio_width", "command_loss"):
        value = getattr(args, field)
        if value is not None:
            network[field] = value
    if args.burst is not None:
        network["burst"] = _burst(args.burst)
        network.pop("loss", None)  # a file's loss gives way to the flag's bursty model
    if network:
        data["network"] = network
    try:
        return scenario_from_dict(data)
    except ConfigError as exc:
        message = str(exc)
        field = message.split(" ", 1)[0]
        if field in FLAG_OF_FIELD and not args.config:
            message = FLAG_OF_FIELD[field] + message[len(field):]
        elif args.config:
            message = f"--config {args.config}: {message}"
        fail(message, prog)


def check_run_memory(s: Scenario, engine: str, prog: str = "launch.py", **need: int) -> None:
    """Exit 2 with one line if the run cannot fit in the memory available now."""
    available, total = memory_limits()
    try:
        check_memory(s, engine, available, total, **need)
    except ConfigError as exc:
        fail(str(exc), prog)


def run_mission(argv: list[str]) -> int:
    """The default command: one mission on the chosen engine."""
    args = mission_parser().parse_args(argv)
    scenario = scenario_from_args(args)
    engine = args.engine or "networked"
    animation, animation_ticks = animation_options(args)
    recording = record_option(args)
    if args.view is not None and engine != "networked":
        fail("--view needs the networked engine (the broker publishes what the page shows)")
    if args.view is not None and not 0 <= args.view <= 65535:
        fail(f"--view takes a port in [0, 65535], got {args.view}")
    # Imported here: the broker process parses these flags too and should not pay for them.
    from experiments.missions import ideal_memory_need, run_ideal_mission
    from experiments.results import RunFolderError, mark_unfinished, new_run_dir, prepare_run_dir, read_summary

    if args.policy is not None:
        if engine != "networked":
            fail("--policy needs the networked engine (the ideal engine's rollout of a policy is "
                 "learn.batch, docs/rl.md)")
        from swarm.policy import PolicyError, load_policy

        try:
            load_policy(args.policy)
        except PolicyError as exc:
            fail(f"--policy: {exc}")
    if engine == "networked":
        clock, time_scale = networked_options(args)
        check_run_memory(scenario, "networked", recorded_states=scenario.steps + 1, clock=clock)
    else:
        check_run_memory(scenario, "ideal", **ideal_memory_need(scenario))
    try:
        out = (prepare_run_dir(args.out, scenario, overwrite=args.overwrite, picture=not args.no_snapshot)
               if args.out is not None else new_run_dir("runs", f"{scenario.strategy}-{engine}"))
    except RunFolderError as exc:
        fail(str(exc))
    stop_on_sigterm()
    printed = False

    async def show_summary(summary: dict) -> None:
        nonlocal printed
        print_summary(summary, as_json=args.json, animation=animation)
        printed = True
        if args.view is not None and sys.stdin.isatty() and sys.stdout.isatty():
            sys.stderr.write(f"the live view at {summary['view_url']} keeps the final state; "
                             "Ctrl-C to stop\n")
            await asyncio.Event().wait()

    try:
        if engine == "networked":
            from runtime.local import NetworkedError, run_networked_mission

            try:
                summary = asyncio.run(run_networked_mission(
                    scenario, out, clock=clock, time_scale=time_scale,
                    agents_per_process=args.agents_per_process, progress=not args.no_progress,
                    picture=not args.no_snapshot, snapshot_format=args.snapshot_format,
                    animation=animation, animation_ticks=animation_ticks, view_port=args.view,
                    record_path=recording, on_summary=show_summary, policy_file=args.policy))
            except NetworkedError as exc:
                mark_unfinished(out, scenario, engine, "failed", str(exc))
                sys.stderr.write(f"launch.py: error: {exc}\n")
                return 1
        else:
            summary = run_ideal_mission(scenario, out, progress=not args.no_progress,
                                        picture=not args.no_snapshot, snapshot_format=args.snapshot_format,
                                        animation=animation, animation_ticks=animation_ticks,
                                        recording=recording)
    except KeyboardInterrupt:
        if printed:  # Ctrl-C while the live view showed the end: the mission itself completed
            return 0
        marked = mark_unfinished(out, scenario, engine, "interrupted") or read_summary(out) or {}
        processes = "; every broker and agent process stopped" if engine == "networked" else ""
        sys.stderr.write(f"launch.py: interrupted after {marked.get('trials', 0)} of {scenario.trials} "
                         f"trial(s){processes}; what was done is in {out} "
                         f"(summary.json: {marked.get('status', 'no summary')})\n")
        return 130
    except OSError as exc:  # the results folder failed under the run (disk full, removed)
        sys.stderr.write(f"launch.py: error: cannot write the results to {out}: "
                         f"{exc.strerror or exc}{f' ({exc.filename})' if exc.filename else ''}\n")
        return 1
    if not printed:
        print_summary(summary, as_json=args.json, animation=animation)
    return 0


def networked_options(args: argparse.Namespace) -> tuple[str, float]:
    """(clock, time_scale) of the networked flags (exits 2 with one line if invalid)."""
    prog = getattr(args, "prog", "launch.py")
    time_scale = 1.0 if args.time_scale is None else args.time_scale
    if not (math.isfinite(time_scale) and time_scale > 0):
        fail(f"--time-scale must be a number > 0 (simulated seconds per wall second), got {time_scale}", prog)
    if args.agents_per_process is not None and not 1 <= args.agents_per_process <= 100_000:
        fail(f"--agents-per-process must be an integer in [1, 100000], got {args.agents_per_process}", prog)
    return args.clock or "virtual", float(time_scale)


