"""A run folder: checked before the run, written as the run goes, marked with how it ended.

A run folder holds ``config.json`` (the scenario, the engine, the user's command and what
produced it: git commit, engine fingerprint, library versions; written first, and itself a
valid ``--config`` input, so ``launch.py --config DIR/config.json`` reruns the run),
``trials.csv`` (one row per finished trial, flushed at once, so an interrupted run keeps what
it had), ``summary.json`` (means and 95% CIs over the trials, and ``status``: ``complete``,
``degraded`` (networked: robots failed on the way), ``interrupted`` or ``failed`` with its
``error``) and ``snapshot.png`` (or .pdf/.svg; trial 0
after 50 s, like the paper's Figs. 2-4). docs/config.md describes both JSON files.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shlex
import shutil
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from experiments.provenance import provenance
from metrics.stats import mean_ci95
from world.config import Scenario, scenario_to_dict
from world.delivery import delivery_shares

# 2: the user's command and a rerun line, provenance (git commit, engine fingerprint,
# versions), the run options a rerun needs; summary.json gained "status".
SCHEMA = "ldrt-run/2"
SCHEMAS_READ = ("ldrt-run/1", SCHEMA)  # run configs --config accepts
SNAPSHOT_FORMATS = ("png", "pdf", "svg")
RUN_FILES = ("config.json", "trials.csv", "summary.json",
             *(f"snapshot.{ext}" for ext in SNAPSHOT_FORMATS))
# summary.json "status": every trial ran and no robot failed; every trial ran but robots failed
# on the way (networked: "status_reason" names them); the run stopped on an error or a trial
# lost every robot ("error"); stopped by the user.
COMPLETE, DEGRADED, FAILED, INTERRUPTED = "complete", "degraded", "failed", "interrupted"


class RunFolderError(ValueError):
    """The results folder cannot take this run; the message is one line for the user."""


def new_run_dir(base: str | os.PathLike = "runs", label: str = "") -> Path:
    """A fresh folder ``base/YYYYmmdd-HHMMSS[-label][-k]`` that did not exist before."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    name = f"{stamp}-{label}" if label else stamp
    for k in range(1000):
        path = Path(base) / (name if k == 0 else f"{name}-{k}")
        try:
            path.mkdir(parents=True)
            return path
        except FileExistsError:
            continue
        except OSError as exc:
            raise RunFolderError(f"cannot create a run folder under {base}: {exc.strerror}") from None
    raise RunFolderError(f"could not create a new run folder under {base}")


def writable_folder(out: str | os.PathLike, flag: str = "--out") -> Path:
    """``out`` as a folder that exists (made if needed) and can be written; RunFolderError if not."""
    text = os.fspath(out)
    if not text.strip():
        raise RunFolderError(f"{flag} needs a folder name, got {text!r}")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"{flag} {path} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise RunFolderError(f"{flag} {path}: cannot write there ({exc.strerror or exc})") from None
    return path


def disk_need(s: Scenario, extra_columns: int = 16, picture: bool = True) -> int:
    """Bytes a run folder will take, roughly: rows, the JSON files, the snapshot."""
    return 64 * 1024 + s.trials * (64 + 24 * extra_columns) + (400 * 1024 if picture else 0)


def prepare_run_dir(out: str | os.PathLike, s: Scenario, *, overwrite: bool = False,
                    picture: bool = True, flag: str = "--out") -> Path:
    """Check ``out`` can take a new run before anything runs, and return it.

    A new or empty folder is used as it is. A folder holding a run (config.json) is refused
    unless ``overwrite``: then that run's files (RUN_FILES: no stale snapshot stays beside new
    results) are deleted first. Any other non-empty folder, a file, a folder that cannot be
    written and a disk without room for the run are refused. RunFolderError says which.
    """
    path = Path(os.fspath(out))
    if path.is_dir() and any(path.iterdir()):
        ours = [p for p in path.iterdir() if p.name in RUN_FILES]
        if not (path / "config.json").is_file():
            names = ", ".join(sorted(p.name for p in path.iterdir())[:3])
            raise RunFolderError(f"{flag} {path} is not empty and holds no run ({names}, ...): "
                                 "give a new or empty folder")
        if not overwrite:
            raise RunFolderError(f"{flag} {path} already holds a run: give a new folder, or add "
                                 "--overwrite to replace that run's files")
        for old in ours:
            old.unlink()
    path = writable_folder(path, flag)
    free = shutil.disk_usage(path).free
    need = disk_need(s, picture=picture)
    if free < need:
        raise RunFolderError(f"{flag} {path}: {free / 2**20:.1f} MiB free, the run needs about "
                             f"{need / 2**20:.1f} MiB")
    return path


def json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as None (JSON has no NaN: a CI of one trial is null)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def rerun_command(out_dir: Path) -> str:
    """The command that reruns the run in ``out_dir`` from its config.json."""
    return f"python launch.py --config {shlex.quote(str(out_dir / 'config.json'))}"


class ResultWriter:
    """Writes one run folder incrementally; as a context manager it marks how the run ended.

    Leaving the ``with`` block by an exception before :meth:`finish` writes summary.json over
    the trials so far with ``status`` "interrupted" (KeyboardInterrupt, cancellation) or
    "failed" (anything else, its message in ``error``).
    """

    def __init__(self, out_dir: str | os.PathLike, scenario: Scenario, engine: str,
                 columns: Iterable[str], extra_config: dict[str, Any] | None = None,
                 command: list[str] | None = None, extra_columns: Iterable[str] = ()):
        self.path = Path(out_dir)
        self.path.mkdir(parents=True, exist_ok=True)
        self.scenario = scenario
        self.engine = engine
        counters = list(columns)  # summed over the trials; extra_columns are only written
        self.columns = ["trial", "observation", "coverage", *counters, *extra_columns]
        self.finished = False
        config = {
            "schema": SCHEMA,
            "engine": engine,
            "scenario": scenario_to_dict(scenario),
            **(extra_config or {}),
            "command": list(sys.argv if command is None else command),
            "rerun": rerun_command(self.path),
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "provenance": provenance(),
        }
        _write_json(self.path / "config.json", config)
        self._csv_file = open(self.path / "trials.csv", "w", newline="")
        self._csv = csv.DictWriter(self._csv_file, fieldnames=self.columns)
        self._csv.writeheader()
        self._csv_file.flush()
        # Kept for the summary: the two metrics per trial and the sum of every other column
        # (not the rows themselves: a million trials must not hold a million dicts).
        self.observation: list[float] = []
        self.coverage: list[float] = []
        self.totals = dict.fromkeys(counters, 0)

    def add_trial(self, row: dict[str, Any]) -> None:
        """Append one finished trial (keys: the columns) and flush it to disk."""
        self._csv.writerow({k: row[k] for k in self.columns})
        self._csv_file.flush()
        self.observation.append(row["observation"])
        self.coverage.append(row["coverage"])
        for name in self.totals:
            self.totals[name] += int(row[name])

    def finish(self, extra: dict[str, Any] | None = None, status: str = COMPLETE) -> dict[str, Any]:
        """Write summary.json from the trials so far and return the summary."""
        self.close()
        summary = summarize(self.scenario, self.engine, self.observation, self.coverage,
                            {"status": status, **(extra or {})})
        _write_json(self.path / "summary.json", summary)
        self.finished = True
        return summary

    def close(self) -> None:
        """Close the CSV without a summary (an aborted run keeps its rows)."""
        if not self._csv_file.closed:
            self._csv_file.close()

    def __enter__(self) -> ResultWriter:
        return self

    def __exit__(self, kind, exc, _tb) -> None:
        self.close()
        if self.finished or kind is None:
            return
        interrupted = issubclass(kind, (KeyboardInterrupt, SystemExit)) or kind.__name__ == "CancelledError"
        try:
            self.finish({"out": str(self.path)} | ({} if interrupted else {"error": one_line(exc)}),
                        status=INTERRUPTED if interrupted else FAILED)
        except OSError:
            pass  # the disk that failed the run may fail this too: the exception says why


def one_line(exc: BaseException) -> str:
    """An exception as one line: its message, or its type when it has none."""
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def mark_unfinished(out_dir: Path, scenario: Scenario, engine: str, status: str,
                    error: str | None = None) -> dict[str, Any] | None:
    """Write summary.json for a run whose own process ended without one (a broker killed).

    Reads the rows trials.csv kept; returns the summary, or None if the folder already has
    a summary or no trials.csv.
    """
    out_dir = Path(out_dir)
    if (out_dir / "summary.json").exists() or not (out_dir / "trials.csv").exists():
        return None
    observation, coverage = [], []
    with open(out_dir / "trials.csv", newline="", errors="replace") as f:
        for row in csv.DictReader(f):
            try:
                values = float(row["observation"]), float(row["coverage"])
            except (TypeError, ValueError, KeyError):
                break  # a row torn by the kill: it and anything after it are not results
            observation.append(values[0])
            coverage.append(values[1])
    extra = {"status": status, "out": str(out_dir), **({"error": error} if error else {})}
    summary = summarize(scenario, engine, observation, coverage, extra)
    _write_json(out_dir / "summary.json", summary)
    return summary


def read_summary(out_dir: str | os.PathLike) -> dict[str, Any] | None:
    """The summary.json of a run folder, or None if it has none (or it cannot be read)."""
    try:
        return json.loads((Path(out_dir) / "summary.json").read_text())
    except (OSError, ValueError):
        return None


def _write_json(path: Path, value: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(json_safe(value), indent=2) + "\n")
    os.replace(tmp, path)


def summarize(scenario: Scenario, engine: str, observation: list[float], coverage: list[float],
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Means and 95% CI half-widths over trials, with the full configuration."""
    observation_mean, observation_ci = mean_ci95(observation)
    coverage_mean, coverage_ci = mean_ci95(coverage)
    messages = (extra or {}).get("messages") or {}
    # What became of the responses asked for (world.delivery), beside the counters it reads.
    delivery = {"delivery": delivery_shares(messages)} if "responses_too_old" in messages else {}
    return json_safe({
        "engine": engine,
        "observation": observation_mean,
        "observation_ci95": observation_ci,
        "coverage": coverage_mean,
        "coverage_ci95": coverage_ci,
        "trials": len(observation),
        "seed": scenario.seed,
        "configuration": scenario_to_dict(scenario),
        **(extra or {}),
        **delivery,
    })
