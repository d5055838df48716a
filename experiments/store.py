"""A set's results on disk, ``OUT/<set>/``: trials.csv and summary.json, checked on load.

trials.csv holds one row per trial (appended and fsynced as each configuration finishes);
summary.json (rewritten atomically) one entry per finished configuration: mean, 95% CI, the
scenario, and the sha256 of its rows as written (``rows_sha256``) and of its tracks file
(``tracks_sha256``, recorded sets). On load an entry counts as done only if its engine
fingerprint is this code's, all its trials are there, both checksums match and its means are
those of its rows: a value cut short (``57.38`` -> ``57.``), a lost row, an edited mean or a
truncated ``.npz`` makes it damaged, and it is recomputed, never used.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from experiments.results import json_safe
from experiments.sweep import Configuration, Sweep
from metrics.stats import mean_ci95
from world.config import scenario_to_dict

# 2: every configuration's entry carries the checksum of its rows (and of its tracks file),
# checked on load; results of schema 1 have none and are recomputed.
SCHEMA = "ldrt-sweep/2"


def _write_atomic(path: Path, data: str | bytes) -> None:
    """Write ``path`` so that a reader (or a kill) sees the old file or the new one, whole."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:  # a full disk: no half-written .tmp left behind
        tmp.unlink(missing_ok=True)
        raise


def rows_checksum(values: list[tuple[str, str]]) -> str:
    """sha256 of one configuration's (observation, coverage) texts, trial by trial, as written."""
    digest = hashlib.sha256()
    for trial, (obs, cov) in enumerate(values):
        digest.update(f"{trial},{obs},{cov}\n".encode())
    return digest.hexdigest()


def file_checksum(path: Path) -> str | None:
    """sha256 of a file's bytes, or None if it cannot be read."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def save_tracks(path: Path, robot_positions: np.ndarray, target_positions: np.ndarray) -> str:
    """Write a tracks .npz atomically; returns its checksum."""
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, robot_positions=robot_positions, target_positions=target_positions)
    data = buf.getvalue()
    _write_atomic(path, data)
    return hashlib.sha256(data).hexdigest()


def tracks_readable(path: Path) -> bool:
    """True if ``path`` is a whole tracks file (every array decompresses)."""
    try:
        with np.load(path) as data:
            return all(data[k].size >= 0 for k in ("robot_positions", "target_positions"))
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return False


def _same_means(entry: dict[str, Any], observation: list[float], coverage: list[float]) -> bool:
    """True if the entry's means are those of the rows (the same computation, bit for bit)."""
    try:
        return (json_safe(mean_ci95(observation)[0]) == entry["observation"]["mean"]
                and json_safe(mean_ci95(coverage)[0]) == entry["coverage"]["mean"])
    except (KeyError, TypeError):
        return False


@dataclass
class Finished:
    """The per-trial values of one finished configuration."""

    observation: list[float]
    coverage: list[float]
    entry: dict[str, Any]  # its summary.json entry (with rows_sha256, tracks_sha256)
    tracks: Path | None = None  # .npz of trajectories for recorded sets


@dataclass
class SetStore:
    """``OUT/<set>/``: trials.csv (per-trial rows) and summary.json (per configuration)."""

    sweep: Sweep
    root: Path
    engine: str = ""  # engine_fingerprint() of this run: older results are not reused
    done: dict[str, Finished] = field(default_factory=dict)
    damaged: list[str] = field(default_factory=list)  # ids whose files failed their checksum
    _entry_texts: dict[str, str] = field(default_factory=dict, repr=False)  # encoded entries

    @property
    def folder(self) -> Path:
        return self.root / self.sweep.name

    @property
    def columns(self) -> list[str]:
        return ["config_id", "strategy", *self.sweep.axis_keys, "trial", "observation", "coverage"]

    def tracks_path(self, config_id: str) -> Path:
        return self.folder / "tracks" / f"{config_id}.npz"

    def load(self) -> None:
        """Read back what a previous run finished; drop anything unfinished, stale or damaged."""
        self.folder.mkdir(parents=True, exist_ok=True)
        wanted = {c.id for c in self.sweep.configurations}
        entries: dict[str, dict] = {}
        summary_path = self.folder / "summary.json"
        if summary_path.exists():
            try:
                summary = json.loads(summary_path.read_text())
                if summary.get("schema") == SCHEMA and summary.get("engine") == self.engine:
                    entries = {e["id"]: e for e in summary.get("configurations", [])
                               if e.get("id") in wanted}
            except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, AttributeError):
                entries = {}  # unreadable: recompute everything of this set
        rows = self._read_rows(set(entries))
        for config_id, entry in entries.items():
            trials = rows.get(config_id, {})
            texts = [trials[k] for k in sorted(trials)]
            if (sorted(trials) != list(range(entry.get("trials", -1)))
                    or rows_checksum(texts) != entry.get("rows_sha256")):
                self.damaged.append(config_id)  # rows missing, torn or altered: recompute
                continue
            observation = [float(obs) for obs, _ in texts]
            coverage = [float(cov) for _, cov in texts]
            if not _same_means(entry, observation, coverage):
                self.damaged.append(config_id)  # summary.json altered: its numbers are not the rows'
                continue
            tracks = self.tracks_path(config_id) if self.sweep.record else None
            if tracks is not None and (file_checksum(tracks) != entry.get("tracks_sha256")
                                       or not tracks_readable(tracks)):
                self.damaged.append(config_id)
                continue
            self.done[config_id] = Finished(observation, coverage, entry, tracks)
        self._rewrite()

    def _read_rows(self, ids: set[str]) -> dict[str, dict[int, tuple[str, str]]]:
        """The (observation, coverage) texts of trials.csv, by configuration and trial."""
        rows: dict[str, dict[int, tuple[str, str]]] = {}
        csv_path = self.folder / "trials.csv"
        if not csv_path.exists():
            return rows
        with open(csv_path, newline="", errors="replace") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames != self.columns:
                return rows
            for row in reader:
                if row.get("config_id") not in ids:
                    continue
                try:
                    trial = int(row["trial"])
                    float(row["observation"]), float(row["coverage"])
                except (TypeError, ValueError, KeyError):
                    trial = -1  # a row torn by a kill mid-write: the checksum will not match
                per = rows.setdefault(row["config_id"], {})
                if trial in per or trial < 0:
                    per[-1] = ("", "")  # a duplicate or torn row: never trust this configuration
                else:
                    per[trial] = (row["observation"], row["coverage"])
        return rows

    def _rewrite(self) -> None:
        """Write trials.csv and summary.json holding exactly what is done, in plan order."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.columns)
        for c in self.sweep.configurations:
            if c.id in self.done:
                writer.writerows(self._rows(c, self.done[c.id]))
        _write_atomic(self.folder / "trials.csv", buf.getvalue())
        self._write_summary()

    def _rows(self, c: Configuration, f: Finished) -> list[list[Any]]:
        point = [c.point[k] for k in self.sweep.axis_keys]
        return [[c.id, c.strategy, *point, trial, repr(obs), repr(cov)]
                for trial, (obs, cov) in enumerate(zip(f.observation, f.coverage, strict=True))]

    def _write_summary(self) -> None:
        s = self.sweep
        done = [c.id for c in s.configurations if c.id in self.done]
        header = {
            "schema": SCHEMA, "engine": self.engine, "set": s.name, "title": s.title,
            "sweep_file": str(s.path),
            "trials": s.trials, "seed": s.seed, "strategies": list(s.strategies),
            "axes": [list(a) for a in s.axes], "total": len(s.configurations),
            "done": len(done), "complete": len(done) == len(s.configurations),
            "configurations": [],
        }
        _write_atomic(self.folder / "summary.json", summary_text(header, [self._entry_text(i) for i in done]))

    def _entry_text(self, config_id: str) -> str:
        """A finished configuration's summary.json entry as text, encoded once: the file is
        rewritten after every configuration, and encoding all of it each time was quadratic
        (0.45 s a write for a 480-configuration set, more than its runs cost)."""
        text = self._entry_texts.get(config_id)
        if text is None:
            text = self._entry_texts[config_id] = json.dumps(json_safe(self.done[config_id].entry), indent=1)
        return text

    def add(self, c: Configuration, f: Finished) -> None:
        """Append one configuration's rows (flushed), then record it in summary.json."""
        if c.id in self.done:
            return
        with open(self.folder / "trials.csv", "a", newline="") as out:
            csv.writer(out, lineterminator="\n").writerows(self._rows(c, f))
            out.flush()
            os.fsync(out.fileno())
        self.done[c.id] = f
        self._write_summary()


def summary_text(header: dict[str, Any], entries: list[str]) -> str:
    """summary.json's text: ``header`` (whose "configurations" is the last key, an empty list)
    with the entries, each already ``json.dumps(entry, indent=1)``, as its list; the very bytes
    ``json.dumps(summary, indent=1)`` gives (JSON's indentation only adds a prefix per level)."""
    text = json.dumps(json_safe(header), indent=1)
    if not entries:
        return text + "\n"
    assert text.endswith('"configurations": []\n}')
    body = ",\n".join("  " + e.replace("\n", "\n  ") for e in entries)
    return text[: -len("[]\n}")] + "[\n" + body + "\n ]\n}\n"


def make_entry(c: Configuration, observation: list[float], coverage: list[float], seconds: float,
               run: str, reused_from: str | None = None,
               estimates: dict[str, list[float]] | None = None) -> dict[str, Any]:
    """summary.json's entry of one finished configuration, with the checksum of its rows (and,
    for a set that asks for them, the mean and 95% CI of each of the engine's estimates)."""
    obs_mean, obs_ci = mean_ci95(observation)
    cov_mean, cov_ci = mean_ci95(coverage)
    entry = {
        "id": c.id, "strategy": c.strategy, "point": c.point, "trials": len(observation),
        "observation": {"mean": obs_mean, "ci95": obs_ci},
        "coverage": {"mean": cov_mean, "ci95": cov_ci},
        "rows_sha256": rows_checksum([(repr(o), repr(v)) for o, v in zip(observation, coverage,
                                                                          strict=True)]),
        "seconds": round(seconds, 4), "run": run,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "scenario": scenario_to_dict(c.scenario),
    }
    if reused_from:
        entry["reused_from"] = reused_from
    if estimates:  # mean and 95% CI over trials of each per-trial estimate (NaN trials left out)
        entry["estimates"] = {}
        for name, values in estimates.items():
            finite = [v for v in values if math.isfinite(v)]
            mean, ci = mean_ci95(finite)
            entry["estimates"][name] = {"mean": mean, "ci95": ci, "trials": len(finite)}
    return entry


def store_copy(store: SetStore, c: Configuration, source: Finished, reused_from: str | None) -> None:
    """Record ``source`` (finished for configuration ``c`` or an identical one) in ``store``."""
    entry = source.entry
    if reused_from is not None or entry["id"] != c.id or entry["strategy"] != c.strategy:
        entry = dict(entry, point=c.point, reused_from=reused_from or entry.get("reused_from"))
    tracks = source.tracks
    if store.sweep.record and source.tracks is not None:
        tracks = store.tracks_path(c.id)
        if tracks != source.tracks:
            tracks.parent.mkdir(parents=True, exist_ok=True)
            _write_atomic(tracks, source.tracks.read_bytes())
    store.add(c, Finished(source.observation, source.coverage, entry, tracks))
