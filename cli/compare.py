"""``launch.py compare``: one scenario under several settings on the same seeds, paired.

    python launch.py compare --robots 12 --targets 12 --trials 100 --vary loss=0,0.2 --vary memory=0,3
    python launch.py compare runs/A runs/B          two (or more) finished run folders

Prints, per setting, observation and coverage (mean, 95 % CI), the paired difference against
the baseline (trial by trial on the same worlds) with its CI and an equivalence verdict at
``--margin``, and the delivery shares that explain it (experiments.compare). Exit status: 0
done, 1 a run failed, 2 bad input (every setting is validated before anything runs), 130
interrupted (the finished settings stay; rerun the same command to resume).
"""

from __future__ import annotations

import argparse
import itertools
import math
import re
import shutil
import sys
from pathlib import Path
from typing import Any

from cli.mission import FLAG_OF_FIELD, check_run_memory, mission_parser, networked_options, scenario_from_args
from cli.parsing import fail, stop_on_sigterm
from experiments.compare import (
    METRICS,
    PLAN_FILE,
    SHARE_LABELS,
    CompareError,
    Setting,
    build_settings,
    check_folders_paired,
    check_paired,
    comparison,
    finished_setting,
    plan_of,
    prepare_compare_dir,
    read_run_folder,
    read_trials,
    setting_folder,
    with_change,
)
from world.config import ConfigError, scenario_from_dict, scenario_to_dict

PROG = "launch.py compare"
DEFAULT_MARGIN = 2.0  # pp: the verdict's equivalence margin unless --margin (the network study's, STUDY.md)
DEFAULT_TRIALS = 20  # per setting, unless --trials or --config
# A paired comparison runs every setting on the same worlds: these stay the base's.
FIXED = {"seed": "the same seed", "trials": "the same trials"}
# Mission flags that make no sense here (compare draws nothing and serves nothing).
MISSION_ONLY = ("--animate", "--animate-ticks", "--view", "--snapshot-format", "--no-snapshot")
GRAMMAR = """\
--vary NAME=V1,V2,...   NAME: a scenario field (comm_radius, network.loss, memory) or its flag
  without the dashes (comm-radius, loss, latency, memory); values comma-separated, each checked
  as the flag's value would be. --burst's values are written with ':' (burst=off,0.05:0.25).
  Several --vary make every combination (the full product, the first --vary varying slowest);
  with --zip their values are paired in order instead (all the same length). The baseline is
  setting 1 (the first values of each) unless --baseline.
examples:
  launch.py compare --robots 12 --targets 12 --trials 100 --vary loss=0,0.2 --vary latency=0,0.3 --vary memory=0,3
  launch.py compare --vary strategy=apf,ldrt --trials 50 --margin 2
  launch.py compare runs/A runs/B          (refused unless both ran the same seed and trial numbers)
"""


def parser() -> argparse.ArgumentParser:
    """The mission's scenario flags plus those of a comparison."""
    p = mission_parser(prog=PROG)
    p.description = ("Run one scenario under several settings on the same seeds (or read finished run "
                     "folders) and print each setting's observation and coverage, the paired difference "
                     "against a baseline with its 95% CI and an equivalence verdict, and the delivery "
                     "shares that explain it.")
    p.epilog = GRAMMAR
    for action in p._actions:  # argparse has no public way to edit a flag it was given
        if any(flag in MISSION_ONLY for flag in action.option_strings):
            action.help = argparse.SUPPRESS
        elif "--engine" in action.option_strings:
            action.help = ("ideal (default): synchronous, vectorised; networked: each setting as a "
                           "mission of broker and agent processes over Zenoh")
        elif "--out" in action.option_strings:
            action.help = ("results folder: compare.json and one run folder per setting (default a new "
                           "folder under runs/); the same command with the same --out resumes")
        elif "--trials" in action.option_strings:
            action.help = f"trials per setting, the same in each (default {DEFAULT_TRIALS})"
        elif "--overwrite" in action.option_strings:
            action.help = "--out may hold another comparison: its files are deleted first"
    p.add_argument("folders", nargs="*", type=Path, metavar="RUN",
                   help="finished run folders to compare instead of running settings")
    p.add_argument("--vary", action="append", default=[], metavar="NAME=V1,V2,...",
                   help="a field and its values, one setting per value (see below); repeatable")
    p.add_argument("--zip", action="store_true",
                   help="pair the values of several --vary in order instead of every combination")
    p.add_argument("--baseline", metavar="SETTING",
                   help="the setting differences are taken against: its number, NAME=V[,NAME=V] or "
                        "a run folder (default the first)")
    p.add_argument("--margin", type=float, default=DEFAULT_MARGIN, metavar="PP",
                   help=f"equivalence margin in percentage points for the verdict: equivalent (the "
                        f"90%% CI inside +-PP), different (the 95%% CI excludes 0) or inconclusive "
                        f"(default {DEFAULT_MARGIN:g})")
    return p


# ---------------------------------------------------------------- the --vary grammar

def field_names() -> dict[str, str]:
    """Every name --vary takes -> the field path it sets."""
    names: dict[str, str] = {}
    for path, flag in FLAG_OF_FIELD.items():
        names[path] = path
        names[path.split(".")[-1]] = path
        names[flag.lstrip("-")] = path
    names["density"] = "density"
    return names


def parse_vary(text: str) -> tuple[str, str, list[str]]:
    """``NAME=V1,V2`` -> (name as typed, field path, value texts); exits 2 with one line."""
    name, sep, values = text.partition("=")
    name = name.strip().lstrip("-")
    if not sep or not name or not values.strip():
        fail(f"--vary takes NAME=V1,V2,... (e.g. loss=0,0.2), got {text!r}", PROG)
    path = field_names().get(name) or field_names().get(name.replace("_", "-"))
    if path is None:
        fail(f"--vary {name}: not a scenario field or flag (e.g. loss, latency, memory, "
             f"comm_radius, strategy; launch.py --help lists them)", PROG)
    if path in FIXED:
        fail(f"--vary {name}: a paired comparison runs every setting on {FIXED[path]}; give --{path} "
             "once instead", PROG)
    items = [v.strip() for v in values.split(",")]
    if any(not v for v in items):
        fail(f"--vary {name}: an empty value in {values!r} (values are comma-separated)", PROG)
    if len(set(items)) != len(items):
        fail(f"--vary {name}: a value is given twice in {values!r}", PROG)
    return name, path, items


def vary_value(path: str, text: str) -> Any:
    """A value's text as the scenario takes it (numbers, booleans and --burst's PGB:PBG[:LG:LB])."""
    if path == "network.burst":
        if text.lower() in ("off", "none"):
            return None
        parts = text.split(":")
        keys = ["p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"]
        try:
            if len(parts) not in (2, 4):
                raise ValueError
            return dict(zip(keys, (float(v) for v in parts), strict=False))
        except ValueError:
            raise ConfigError(f"burst takes off or PGB:PBG[:LOSS_GOOD:LOSS_BAD] (probabilities), "
                              f"got {text!r}") from None
    if path == "extrapolate":
        if text.lower() not in ("true", "false", "on", "off", "yes", "no", "1", "0"):
            raise ConfigError(f"extrapolate takes true or false, got {text!r}")
        return text.lower() in ("true", "on", "yes", "1")
    return text  # converted and checked by world.config like a config file's text


_MSGSPEC = re.compile(r"Expected `(\w+)[^`]*`, got `\w+`")
_KINDS = {"int": "an integer", "float": "a number", "str": "text", "bool": "true or false"}


def one_value_error(name: str, text: str, exc: ConfigError) -> str:
    """A ConfigError about one --vary value, in the user's terms."""
    message = str(exc)
    kind = _MSGSPEC.search(message)
    if kind:
        message = f"must be {_KINDS.get(kind.group(1), kind.group(1))}"
    return f"--vary {name}={text}: {message}"


def base_mapping(args: argparse.Namespace) -> dict[str, Any]:
    """The base scenario as plain data (with --density kept as such, so a varied robot count
    gets its own arena)."""
    data = scenario_to_dict(scenario_from_args(args))
    if args.density is not None:
        data.pop("arena_size", None)
        data["density"] = args.density
    return data


def settings_of_vary(args: argparse.Namespace) -> list[Setting]:
    """Every setting the --vary flags ask for, each validated (exits 2 with one line)."""
    base = base_mapping(args)
    axes = []
    for text in args.vary:
        name, path, items = parse_vary(text)
        if any(path == other for _, other, _ in axes):
            fail(f"--vary {name}: that field is varied twice", PROG)
        values = []
        for item in items:
            try:
                value = vary_value(path, item)
                scenario_from_dict(with_change(base, path, value))
            except ConfigError as exc:
                fail(one_value_error(name, item, exc), PROG)
            values.append((item, value))
        axes.append((name, path, values))
    if args.zip:
        lengths = {len(values) for _, _, values in axes}
        if len(lengths) > 1:
            fail("--zip pairs the values of every --vary in order: give each the same number of values, "
                 f"got {', '.join(f'{n} {len(v)}' for n, _, v in axes)}", PROG)
        combos = list(zip(*(values for _, _, values in axes), strict=True))
    else:
        combos = list(itertools.product(*(values for _, _, values in axes)))
    if len(combos) < 2:
        fail("compare needs at least two settings: give --vary NAME=V1,V2 (or two run folders)", PROG)
    changes = []
    for combo in combos:
        label = " ".join(f"{name}={item}" for (name, _, _), (item, _) in zip(axes, combo, strict=True))
        changes.append((label, {path: value for (_, path, _), (_, value) in zip(axes, combo, strict=True)}))
    try:
        return build_settings(base, changes)
    except CompareError as exc:
        fail(str(exc), PROG)
        raise


def baseline_index(settings: list[Setting], text: str | None) -> int:
    """The index of --baseline among ``settings`` (exits 2 with one line)."""
    if text is None:
        return 0
    if text.isdigit() and 1 <= int(text) <= len(settings):
        return int(text) - 1
    wanted = {k.strip().lstrip("-"): v.strip() for k, _, v in
              (part.partition("=") for part in text.split(","))}
    for k, s in enumerate(settings):
        if s.folder is not None and Path(text).resolve() == s.folder.resolve():
            return k
        given = dict(part.split("=", 1) for part in s.label.split(" ") if "=" in part)
        if s.folder is None and given == wanted:
            return k
    fail(f"--baseline {text}: not one of the settings (give 1-{len(settings)}, a setting like "
         f"{settings[0].label.replace(' ', ',')}, or one of the run folders)", PROG)
    return 0


# ---------------------------------------------------------------- running

def run_settings(settings: list[Setting], out: Path, engine: str, args: argparse.Namespace,
                 progress: bool) -> None:
    """Run every setting not already finished in ``out``, each into its own run folder."""
    from experiments.missions import run_ideal_mission

    total = len(settings)
    for k, s in enumerate(settings):
        s.folder = out / setting_folder(k, s)
        s.engine = engine
        if finished_setting(s.folder, s):
            s.rows, s.messages = read_trials(s.folder)
            print(f"setting {k + 1}/{total} ({s.label}): finished earlier, reused", file=sys.stderr, flush=True)
            continue
        if s.folder.exists():
            shutil.rmtree(s.folder)  # an unfinished setting: its rows are recomputed from trial 0
        print(f"setting {k + 1}/{total} ({s.label}): {s.scenario.trials} trial(s) on the {engine} engine",
              file=sys.stderr, flush=True)
        if engine == "networked":
            import asyncio

            from runtime.local import NetworkedError, run_networked_mission

            clock, time_scale = networked_options(args)
            try:
                summary = asyncio.run(run_networked_mission(
                    s.scenario, s.folder, clock=clock, time_scale=time_scale,
                    agents_per_process=args.agents_per_process, progress=progress, picture=False))
            except NetworkedError as exc:
                raise CompareError(f"setting {s.label}: {exc}") from None
            if summary.get("status") not in ("complete", None):
                raise CompareError(f"setting {s.label}: the mission ended {summary.get('status')} "
                                   f"({summary.get('status_reason') or summary.get('error')})")
        else:
            run_ideal_mission(s.scenario, s.folder, progress=progress, picture=False)
        s.rows, s.messages = read_trials(s.folder)


# ---------------------------------------------------------------- printing

def _pm(mean: float | None, half: float | None, signed: bool = False) -> str:
    """``mean +/- half`` (the half-width left out where one trial gives none)."""
    if mean is None or not math.isfinite(mean):
        return "n/a"
    text = f"{mean:+6.2f}" if signed else f"{mean:6.2f}"
    return f"{text} +/- {half:.2f}" if half is not None and math.isfinite(half) else text


def report_lines(result: dict[str, Any], out: Path | None) -> list[str]:
    """The human report of a comparison (experiments.compare.comparison)."""
    rows = result["settings"]
    engines = sorted({r["engine"] for r in rows})
    width = max(len(r["label"]) for r in rows)
    number = len(str(len(rows)))
    base = next(k for k, r in enumerate(rows) if r["difference"] is None)
    lines = [f"compare: {len(rows)} settings, seed {result['seed']}, {result['trials']} trial(s) each "
             f"(trial k is the same world in every setting), engine {', '.join(engines)}",
             f"baseline {base + 1} ({rows[base]['label']}); difference = setting - baseline, trial by trial, "
             f"95% CI; verdict at +-{result['margin']:g} pp (TOST)"]
    names = {"observation": "observation (eq. 1), %", "coverage": "coverage (eq. 2), %"}
    for metric in METRICS:
        lines.append(f"{names[metric]}:")
        for k, r in enumerate(rows):
            d = r["difference"]
            diff = "baseline" if d is None else (
                f"{_pm(d[metric]['mean'], d[metric]['ci95'], signed=True)}  {d[metric]['verdict']}")
            lines.append(f"  {k + 1:>{number}}  {r['label']:<{width}}  "
                         f"{_pm(r[metric], r[metric + '_ci95']):>16}   {diff}")
    keys = next((list(r["shares"]) for r in rows if r["shares"]), None)
    if keys:
        lines.append("responses awaited (one per ordered pair in range per tick), what became of them:")
        heads = [SHARE_LABELS.get(key, key.replace("_", " ")) for key in keys]
        widths = [max(len(head), 7) for head in heads]
        header = "  ".join(f"{head:>{w}}" for head, w in zip(heads, widths, strict=True))
        lines.append(f"  {'':>{number}}  {'':<{width}}  {header}")
        for k, r in enumerate(rows):
            cells = ("no robot in range of another" if r["shares"] is None else
                     "  ".join(f"{100 * r['shares'].get(key, math.nan):{w - 2}.1f} %"
                               for key, w in zip(keys, widths, strict=True)))
            lines.append(f"  {k + 1:>{number}}  {r['label']:<{width}}  {cells}")
    for k, r in enumerate(rows):
        if r["note"]:
            lines.append(f"  {k + 1}: {r['note']}")
    if out is not None:
        first = next((r["out"] for r in rows if r["out"]), None)
        lines += [f"results in {out}",
                  f"  files {PLAN_FILE}, comparison.json and a run folder per setting"
                  + (f" ({Path(first).name}, ...)" if first else "")]
    return lines


def main(argv: list[str] | None = None) -> int:
    """`launch.py compare`: returns the exit status."""
    import json

    argv = list(sys.argv[2:] if argv is None else argv)
    args = parser().parse_args(argv)
    for flag in MISSION_ONLY:
        dest = flag.lstrip("-").replace("-", "_")
        default = {"animate_ticks": 200, "snapshot_format": "png", "no_snapshot": False}.get(dest)
        if getattr(args, dest) != default:
            fail(f"{flag} is a mission's flag: compare draws and serves nothing (run the setting as a "
                 "mission for that)", PROG)
    if not (math.isfinite(args.margin) and args.margin > 0):
        fail(f"--margin must be a number of percentage points > 0, got {args.margin:g}", PROG)
    if args.folders and args.vary:
        fail("give run folders or --vary, not both", PROG)
    if args.folders:
        return compare_folders(args)
    if not args.vary:
        fail("compare needs --vary NAME=V1,V2,... or two run folders (launch.py compare --help)", PROG)
    engine = args.engine or "ideal"
    if args.trials is None and args.config is None:
        args.trials = DEFAULT_TRIALS  # a mission's 1 would give no CI to judge a difference by
    settings = settings_of_vary(args)
    check_paired(settings)
    base = baseline_index(settings, args.baseline)
    if engine == "networked":
        for s in settings:
            check_run_memory(s.scenario, "networked", PROG, recorded_states=0)
    else:
        from experiments.missions import ideal_memory_need

        for s in settings:
            check_run_memory(s.scenario, "ideal", PROG, **ideal_memory_need(s.scenario))
    from experiments.results import RunFolderError, new_run_dir

    # What decides the numbers (a resume must match it); how they are shown does not.
    options = dict(zip(("clock", "time_scale"), networked_options(args), strict=True)) if engine == "networked" else {}
    plan = plan_of(settings, engine, options)
    try:
        out = args.out if args.out is not None else new_run_dir("runs", "compare")
        prepare_compare_dir(out, plan, overwrite=args.overwrite)
    except (CompareError, RunFolderError) as exc:
        fail(str(exc), PROG)
    stop_on_sigterm()
    try:
        run_settings(settings, out, engine, args, progress=not args.no_progress)
    except KeyboardInterrupt:
        done = sum(1 for s in settings if s.rows)
        sys.stderr.write(f"{PROG}: interrupted after {done} of {len(settings)} setting(s); they are in "
                         f"{out} (rerun the same command to resume)\n")
        return 130
    except CompareError as exc:
        sys.stderr.write(f"{PROG}: error: {exc}\n")
        return 1
    result = comparison(settings, base, args.margin)
    result["out"] = str(out)
    result["engine"] = engine
    from experiments.results import json_safe

    (out / "comparison.json").write_text(json.dumps(json_safe(result), indent=2) + "\n")
    emit(result, out, args.json)
    return 0


def compare_folders(args: argparse.Namespace) -> int:
    """``launch.py compare RUN RUN ...``: the same report over finished run folders."""
    if len(args.folders) < 2:
        fail("compare needs at least two run folders", PROG)
    try:
        settings = [read_run_folder(path) for path in args.folders]
        check_folders_paired(settings)
    except CompareError as exc:
        fail(str(exc), PROG)
    base = baseline_index(settings, args.baseline)
    result = comparison(settings, base, args.margin)
    for row in result["settings"]:  # say what each folder changed against the baseline
        row["values"] = row["differs_in"]
    emit(result, None, args.json)
    return 0


def emit(result: dict[str, Any], out: Path | None, as_json: bool) -> None:
    """The report on stdout, or with --json on stderr and the result alone on stdout."""
    import json

    from experiments.results import json_safe

    lines = report_lines(result, out)
    if out is None:
        for k, row in enumerate(result["settings"]):
            if row["differs_in"]:
                lines.append(f"  {k + 1} differs from the baseline in: "
                             + ", ".join(f"{key} {value}" for key, value in row["differs_in"].items()))
    print("\n".join(lines), file=sys.stderr if as_json else sys.stdout, flush=True)
    if as_json:
        print(json.dumps(json_safe(result)), flush=True)


__all__ = ["PLAN_FILE", "main", "parser"]
