"""What a mission prints: the two metrics and what they mean, the message statistics grouped,
warnings a wall-clock run earned, where the results are; or, with ``--json``, the summary as
the only thing on stdout (the human lines go to stderr).
"""

from __future__ import annotations

import json
import sys
from typing import Any, TextIO

# What the two numbers are, printed beside them (eqs. 1-2 of the paper, metrics/).
MEANING = {"observation": "share of the targets within sr of at least one robot (eq. 1)",
           "coverage": "share of the arena inside the robots' sensing discs (eq. 2)"}
MESSAGES_EXPLAINED = 'docs/protocol.md, "Message statistics"'
# Wall clock only: commands that missed their tick (counter names of runtime.broker.STAT_NAMES).
MISSED_COMMANDS = ("commands_missing", "commands_late")


def metrics_lines(summary: dict[str, Any]) -> list[str]:
    """Observation and coverage, each with its 95% CI and what it means, then over what."""
    trials = summary["trials"]
    lines = []
    for name, meaning in MEANING.items():
        value, half = summary[name], summary[f"{name}_ci95"]
        number = "n/a" if value is None else f"{value:.2f} %"
        ci = "no CI with 1 trial" if half is None else f"95% CI +/- {half:.2f}"
        lines.append(f"{name:<11} {number} ({ci}): {meaning}")
    lines.append(f"  each the mean over {trials} trial{'' if trials == 1 else 's'} of its average over "
                 f"every step; seed {summary['seed']}, engine {summary['engine']}")
    return lines


def message_groups(messages: dict[str, int]) -> list[tuple[str, list[tuple[str, int]]]]:
    """Counters grouped by the word before the first underscore, in their own order:
    ``requests_lost`` -> ("requests", [("lost", n), ...]). Driven by the names only, so a
    counter added or renamed lands in its group without a change here."""
    groups: dict[str, list[tuple[str, int]]] = {}
    for name, value in messages.items():
        group, _, rest = name.partition("_")
        groups.setdefault(group, []).append((rest.replace("_", " "), value))
    return list(groups.items())


def message_lines(messages: dict[str, int]) -> list[str]:
    """One line per group of counters, aligned, under a header that says where they are explained."""
    groups = message_groups(messages)
    width = max(len(group) for group, _ in groups)
    lines = [f"messages, summed over the trials (what each counts: {MESSAGES_EXPLAINED}):"]
    for group, items in groups:
        values = ", ".join(f"{label} {value}" if label else str(value) for label, value in items)
        lines.append(f"  {group.ljust(width)}  {values}")
    return lines


DELIVERY_LABELS = {"on_time": "on time", "late_within_memory": "late within memory", "too_old": "too old",
                   "lost": "lost", "unanswered": "unanswered"}


def delivery_line(delivery: dict[str, float | None]) -> str | None:
    """The responses asked for (one per request in range), by what became of them
    (world.delivery), as percentages; the
    ``unanswered`` share only where there is one (the wall clock); None if nothing was asked."""
    if delivery.get("on_time") is None:
        return None
    parts = [f"{label} {100.0 * delivery[name]:.1f} %" for name, label in DELIVERY_LABELS.items()
             if name != "unanswered" or delivery.get(name)]
    return "  delivery   " + ", ".join(parts)


def wall_clock_warning(summary: dict[str, Any]) -> str | None:
    """A line when a wall-clock run's robots missed commands, or None."""
    messages = summary.get("messages") or {}
    if summary.get("clock") != "wall" or not any(messages.get(k) for k in MISSED_COMMANDS):
        return None
    c = summary.get("configuration") or {}
    steps = round(c.get("duration", 0) / c.get("dt", 1)) if c.get("dt") else 0
    expected = c.get("robots", 0) * steps * summary.get("trials", 0)
    missing, late = (int(messages.get(k, 0)) for k in MISSED_COMMANDS)
    return (f"warning: wall clock: {missing} of {expected} robot commands did not arrive by the end "
            f"of their tick (zero force applied; {late} of them came later): the agents could not "
            f"keep up at --time-scale {summary.get('time_scale', 1):g}; lower it for results nearer "
            "the virtual clock's")


def print_summary(summary: dict[str, Any], as_json: bool, human: TextIO | None = None) -> None:
    """The human lines (on stderr with --json), then with --json the summary alone on stdout."""
    out = human or (sys.stderr if as_json else sys.stdout)
    lines = metrics_lines(summary)
    if summary.get("messages"):
        lines += message_lines(summary["messages"])
        shares = delivery_line(summary.get("delivery") or {})
        if shares:
            lines.append(shares)
    if summary.get("status", "complete") != "complete":
        why = summary.get("error") or summary.get("status_reason")
        lines.append(f"status: {summary['status']}" + (f" ({why})" if why else ""))
    lines.append(f"results in {summary['out']}")
    print("\n".join(lines), file=out, flush=True)
    warning = wall_clock_warning(summary)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    if as_json:
        print(json.dumps(summary), flush=True)
