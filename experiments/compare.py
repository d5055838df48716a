"""One scenario under several settings on the same seeds: paired differences and why.

A *setting* is the scenario with some fields changed (``launch.py compare --vary ...``) or a
finished run folder (``launch.py compare runs/A runs/B``). Every setting runs the same seed
and trial numbers, so trial k of each is the same world (the same initial positions, target
motions and draws; experiments.sweep's counter-based draws): the difference of two settings
is taken trial by trial (paired), whose CI is much tighter than the two settings' own CIs
side by side.

Each setting's delivery shares explain a difference: of the responses the robots awaited (one
per ordered pair in range per tick), the share heard on time, late but within memory, too old
to use, and lost (request or response), from the message counters every run folder holds
(world.delivery; :func:`delivery_shares`).

A comparison is written as it runs: ``OUT/compare.json`` (the plan) first, then one ordinary
run folder per setting (``OUT/01_loss=0_memory=0/`` ...), each complete before the next
starts. Rerunning the same command with the same ``--out`` reuses every setting whose folder
is complete and was computed by the same engine code.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from metrics.stats import equivalence, mean_ci95
from world.config import ConfigError, Scenario, scenario_from_dict, scenario_to_dict
from world.delivery import delivery_shares as world_delivery_shares

PLAN_FILE = "compare.json"
PLAN_SCHEMA = "ldrt-compare/1"
METRICS = ("observation", "coverage")
# Column heads of the shares (world.delivery.SHARE_NAMES; "late": a folder without too_old).
SHARE_LABELS = {"on_time": "on time", "late_within_memory": "late, in memory", "too_old": "too old",
                "lost": "lost", "unanswered": "unanswered", "late": "late"}


class CompareError(ValueError):
    """A comparison cannot be made; the message is one line for the user."""


@dataclass
class Setting:
    """One arm of a comparison: its label, the values that define it, its trials once run."""

    label: str
    values: dict[str, Any]
    scenario: Scenario
    folder: Path | None = None
    engine: str = "ideal"
    rows: list[dict[str, float]] = field(default_factory=list)  # trials.csv, by trial number
    messages: dict[str, int] = field(default_factory=dict)


# ---------------------------------------------------------------- the settings

def with_change(base: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """``base`` (plain scenario data) with one field path (a Scenario field, ``network.FIELD``
    or ``density``) set, as the flag would set it: ``density`` replaces ``arena_size`` and
    the reverse; a bursty loss replaces ``network.loss``."""
    data = copy.deepcopy(base)
    if path == "density":
        data.pop("arena_size", None)
    elif path == "arena_size":
        data.pop("density", None)
    if path.startswith("network."):
        network = dict(data.get("network") or {})
        network[path.split(".", 1)[1]] = value
        if path == "network.burst" and value is not None:
            network.pop("loss", None)
        data["network"] = network
    else:
        data[path] = value
    return data


def field_value(s: Scenario, path: str) -> Any:
    """The value of a field path of ``s`` as plain data (``density``: the robots per 100 x 100 m)."""
    if path == "density":
        return s.robot_density
    data = scenario_to_dict(s)
    for part in path.split("."):
        data = data[part]
    return data


def build_settings(base: dict[str, Any], changes: list[tuple[str, dict[str, Any]]]) -> list[Setting]:
    """One Setting per (label, {field path: value}) over the ``base`` scenario mapping, each
    validated by world.config like a config file (CompareError naming the setting and the
    problem); values may be text, converted as a config file's are."""
    settings = []
    for label, values in changes:
        data = base
        for path, value in values.items():
            data = with_change(data, path, value)
        try:
            scenario = scenario_from_dict(data)
        except ConfigError as exc:
            raise CompareError(f"setting {label}: {exc}") from None
        settings.append(Setting(label, {p: field_value(scenario, p) for p in values}, scenario))
    return settings


def check_paired(settings: list[Setting]) -> None:
    """CompareError unless every setting has the baseline's seed and trial count."""
    first = settings[0]
    for s in settings[1:]:
        for name in ("seed", "trials"):
            a, b = getattr(first.scenario, name), getattr(s.scenario, name)
            if a != b:
                raise CompareError(f"{first.label} and {s.label} are not paired: {name} {a} against "
                                   f"{b} (a paired comparison needs the same seed and trials)")


# ---------------------------------------------------------------- run folders

def read_run_folder(path: Path) -> Setting:
    """A finished run folder (config.json, trials.csv) as a Setting; CompareError if unusable."""
    path = Path(path)
    try:
        config = json.loads((path / "config.json").read_text())
        scenario = scenario_from_dict(config["scenario"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else str(exc).splitlines()[0]
        raise CompareError(f"{path} is not a run folder (config.json: {why})") from None
    setting = Setting(str(path), {}, scenario, folder=path, engine=str(config.get("engine", "?")))
    setting.rows, setting.messages = read_trials(path)
    return setting


def read_trials(path: Path) -> tuple[list[dict[str, float]], dict[str, int]]:
    """A run folder's trials.csv as rows sorted by trial, and every counter summed."""
    try:
        with open(path / "trials.csv", newline="") as f:
            reader = csv.DictReader(f)
            rows = [{k: float(v) for k, v in row.items() if v not in (None, "")} for row in reader]
            columns = reader.fieldnames or []
    except (OSError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else str(exc)
        raise CompareError(f"{path}: cannot read trials.csv ({why})") from None
    rows.sort(key=lambda r: r["trial"])
    counters = [c for c in columns if c not in ("trial", "observation", "coverage")]
    messages = {c: int(sum(r.get(c, 0.0) for r in rows if math.isfinite(r.get(c, 0.0)))) for c in counters}
    return rows, messages


def check_folders_paired(settings: list[Setting]) -> None:
    """CompareError unless the folders ran the same seed and the same trial numbers."""
    first = settings[0]
    trials = [int(r["trial"]) for r in first.rows]
    for s in settings[1:]:
        if s.scenario.seed != first.scenario.seed:
            raise CompareError(f"{first.label} and {s.label} are not paired: seed "
                               f"{first.scenario.seed} against {s.scenario.seed} (a paired "
                               "comparison needs the same seed and trials)")
        theirs = [int(r["trial"]) for r in s.rows]
        if theirs != trials:
            raise CompareError(f"{first.label} and {s.label} are not paired: trials "
                               f"{_span(trials)} against {_span(theirs)} (a paired comparison "
                               "needs the same seed and trials)")
    if not trials:
        raise CompareError(f"{first.label} holds no finished trial")


def _span(trials: list[int]) -> str:
    if not trials:
        return "none"
    if trials == list(range(trials[0], trials[-1] + 1)):
        return f"{trials[0]}-{trials[-1]} ({len(trials)})"
    return f"{len(trials)} trials ({', '.join(map(str, trials[:4]))}, ...)"


def differing_fields(base: Scenario, other: Scenario) -> dict[str, Any]:
    """The scenario fields (``network.x`` for the network's) where ``other`` differs from ``base``."""
    def flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in d.items():
            if isinstance(v, dict) and k == "network":
                out.update(flat(v, f"{k}."))
            else:
                out[prefix + k] = v
        return out

    a, b = flat(scenario_to_dict(base)), flat(scenario_to_dict(other))
    return {k: b[k] for k in b if a.get(k) != b[k]}


# ---------------------------------------------------------------- explaining a difference

def delivery_shares(messages: dict[str, int]) -> dict[str, float] | None:
    """What became of the responses awaited (world.delivery.delivery_shares: on time, late
    within memory, too old, lost; unanswered only where there were any, on the wall clock);
    None when no robot was ever in range of another. A run folder written before the
    ``responses_too_old`` counter gives on time, late and lost."""
    if not messages.get("requests_in_range"):
        return None
    if "responses_too_old" not in messages:
        awaited = messages["requests_in_range"]
        late = messages.get("responses_late", 0)
        on_time = messages.get("responses_sent", 0) - messages.get("responses_lost", 0) - late
        lost = messages.get("requests_lost", 0) + messages.get("responses_lost", 0)
        return {"on_time": on_time / awaited, "late": late / awaited, "lost": lost / awaited}
    shares = world_delivery_shares(messages)
    if not shares.get("unanswered"):
        shares.pop("unanswered", None)
    return shares


def all_late_note(messages: dict[str, int], scenario: Scenario) -> str | None:
    """One line when robots were in range but no response was heard by the decision point
    because every delivered one came after it (or None): what it means with this memory."""
    return late_note(messages, scenario.memory, scenario.network.decision_time)


def late_note(messages: dict[str, int], memory: int, decision_time: float) -> str | None:
    """:func:`all_late_note` from the memory K and the decision time (a summary's configuration)."""
    heard = messages.get("responses_sent", 0) - messages.get("responses_lost", 0)
    late = messages.get("responses_late", 0)
    if not messages.get("requests_in_range", 0) or heard <= 0 or late < heard:
        return None
    if memory == 0:
        meaning = "with memory 0 this is loss 1"
    elif messages.get("responses_too_old", 0) >= late:
        meaning = f"all too old for memory {memory}, so this is loss 1"
    else:
        meaning = f"robots use only reports kept in memory (<= {memory} tick{'s' if memory != 1 else ''} old)"
    return f"every response arrived after the decision point ({decision_time:g} s): {meaning}"


# ---------------------------------------------------------------- paired differences

def paired(baseline: Setting, other: Setting, metric: str, margin: float) -> dict[str, Any]:
    """Mean, 95 % CI and equivalence verdict (at +-margin pp) of other - baseline, trial by trial."""
    diffs = [b[metric] - a[metric] for a, b in zip(baseline.rows, other.rows, strict=True)]
    judged = equivalence(diffs, margin)
    return {"mean": judged.mean, "ci95": judged.half95, "ci90": judged.half90,
            "verdict": judged.verdict, "margin": margin, "trials": len(diffs)}


def setting_summary(s: Setting) -> dict[str, Any]:
    """Means and CIs of one setting's trials, its counters, shares and note."""
    out: dict[str, Any] = {"label": s.label, "values": s.values, "engine": s.engine,
                           "out": None if s.folder is None else str(s.folder), "trials": len(s.rows)}
    for metric in METRICS:
        mean, half = mean_ci95([r[metric] for r in s.rows])
        out[metric], out[f"{metric}_ci95"] = mean, half
    out["messages"] = s.messages
    out["shares"] = delivery_shares(s.messages)
    out["note"] = all_late_note(s.messages, s.scenario)
    return out


def comparison(settings: list[Setting], baseline: int, margin: float) -> dict[str, Any]:
    """The whole comparison as plain data (``--json``): every setting's summary with its
    paired difference against ``settings[baseline]`` (None for the baseline itself)."""
    base = settings[baseline]
    rows = []
    for k, s in enumerate(settings):
        row = setting_summary(s)
        row["difference"] = None if k == baseline else {m: paired(base, s, m, margin) for m in METRICS}
        row["differs_in"] = differing_fields(base.scenario, s.scenario)
        rows.append(row)
    return {"kind": "compare", "baseline": base.label, "margin": margin,
            "seed": base.scenario.seed, "trials": len(base.rows), "settings": rows}


# ---------------------------------------------------------------- the results folder

def setting_folder(index: int, setting: Setting) -> str:
    """The subfolder name of a setting: its number and label, safe as one path component."""
    text = setting.label.replace(" ", "_") or "base"
    safe = "".join(c if c.isalnum() or c in "=._-" else "-" for c in text)
    return f"{index + 1:02d}_{safe}"[:120]


def plan_of(settings: list[Setting], engine: str, options: dict[str, Any]) -> dict[str, Any]:
    """What compare.json holds: enough to tell whether a folder belongs to the same comparison."""
    return {"schema": PLAN_SCHEMA, "engine": engine, "options": options,
            "settings": [{"label": s.label, "values": s.values, "folder": setting_folder(k, s),
                          "scenario": scenario_to_dict(s.scenario)} for k, s in enumerate(settings)]}


def prepare_compare_dir(out: Path, plan: dict[str, Any], overwrite: bool) -> None:
    """Make ``out`` ready for ``plan``: new or empty, or holding the same plan (resume);
    another comparison there is replaced only with ``overwrite``. CompareError otherwise."""
    from experiments.results import RunFolderError, writable_folder

    out = Path(out)
    if out.is_dir() and any(out.iterdir()):
        try:
            old = json.loads((out / PLAN_FILE).read_text())
        except (OSError, ValueError):
            raise CompareError(f"--out {out} is not empty and holds no comparison ({PLAN_FILE}): "
                               "give a new or empty folder") from None
        if old != json.loads(json.dumps(plan)):  # as read back (tuples become lists)
            if not overwrite:
                raise CompareError(f"--out {out} holds another comparison: give a new folder, or "
                                   "add --overwrite to replace it")
            import shutil

            for entry in old.get("settings", []):
                folder = out / str(entry.get("folder", ""))
                if entry.get("folder") and folder.is_dir():
                    shutil.rmtree(folder)
            (out / PLAN_FILE).unlink()
    try:
        writable_folder(out)
    except RunFolderError as exc:
        raise CompareError(str(exc)) from None
    tmp = out / (PLAN_FILE + ".tmp")
    tmp.write_text(json.dumps(plan, indent=2) + "\n")
    os.replace(tmp, out / PLAN_FILE)


def finished_setting(folder: Path, setting: Setting) -> bool:
    """Whether ``folder`` holds this setting's complete run, by the current engine code."""
    from experiments.provenance import engine_fingerprint
    from experiments.results import read_summary

    summary = read_summary(folder) or {}
    try:
        config = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError):
        return False
    return (summary.get("status") == "complete" and summary.get("trials") == setting.scenario.trials
            and config.get("scenario") == json.loads(json.dumps(scenario_to_dict(setting.scenario)))
            and (config.get("provenance") or {}).get("engine_fingerprint") == engine_fingerprint())
