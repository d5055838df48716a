"""One trial as an MCAP file of ROS 2 messages (``--record run.mcap``), written as it runs.

Foxglove (and every ROS 2 tool that reads MCAP) opens it: schema encoding ``ros2msg``, CDR
payloads, standard message types where there are ones (geometry_msgs/PoseArray,
visualization_msgs/MarkerArray) and three small custom ones (``ldrt_msgs/msg/...``, their
definitions below and in docs/recording.md). The log time of every message is simulated time
(tick x dt, in nanoseconds from 0), so a file's timeline is the mission's.

Per state t = 0..steps (the state at t x dt s):

* ``/ldrt/robots``, ``/ldrt/targets``: the poses (z = 0, identity orientation);
* ``/ldrt/markers``: the sensing discs (radius sr) and radio discs (cr) of the live robots,
  the links heard during tick t (robot i got robot j's response by its decision point), the
  failed robots, and the arena's edge;
* ``/ldrt/metrics``: eqs. 1-2 of state t (t >= 1) and their running means, with the message
  counters so far where the engine counts per tick (the networked broker);
* ``/ldrt/failures``: a robot failed (or resumed), when it happened;
* ``/ldrt/trial``: at the end, the trial's means and its message counters.

The file is flushed after every tick (one MCAP chunk per tick): a run killed in the middle
leaves a file whose ticks up to the last complete one read back (:func:`read_recording`
reads a file without its summary section).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

SCHEMA_VERSION = 1  # of the ldrt_msgs types and the topic layout (docs/recording.md)
FRAME = "arena"
TOPICS = ("/ldrt/robots", "/ldrt/targets", "/ldrt/markers", "/ldrt/metrics", "/ldrt/failures",
          "/ldrt/trial")

_SEP = "=" * 80 + "\n"


def _msgdef(main: str, *deps: tuple[str, str]) -> str:
    """A concatenated ROS 2 message definition: the type, then each dependency as MSG: blocks."""
    return main + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps)


_HEADER = ("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id\n")
_TIME = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n")
_DURATION = ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n")
_POSE = ("geometry_msgs/Pose", "Point position\nQuaternion orientation\n")
_POINT = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n")
_QUAT = ("geometry_msgs/Quaternion", "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")
_VECTOR = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n")
_COLOR = ("std_msgs/ColorRGBA", "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n")

POSE_ARRAY = _msgdef("std_msgs/Header header\ngeometry_msgs/Pose[] poses\n",
                     _HEADER, _TIME, _POSE, _POINT, _QUAT)
# ROS 2 Humble's visualization_msgs/Marker, field for field.
MARKER = """\
int32 ARROW=0
int32 CUBE=1
int32 SPHERE=2
int32 CYLINDER=3
int32 LINE_STRIP=4
int32 LINE_LIST=5
int32 CUBE_LIST=6
int32 SPHERE_LIST=7
int32 POINTS=8
int32 TEXT_VIEW_FACING=9
int32 MESH_RESOURCE=10
int32 TRIANGLE_LIST=11
int32 ADD=0
int32 MODIFY=0
int32 DELETE=2
int32 DELETEALL=3
std_msgs/Header header
string ns
int32 id
int32 type
int32 action
geometry_msgs/Pose pose
geometry_msgs/Vector3 scale
std_msgs/ColorRGBA color
builtin_interfaces/Duration lifetime
bool frame_locked
geometry_msgs/Point[] points
std_msgs/ColorRGBA[] colors
string texture_resource
sensor_msgs/CompressedImage texture
UVCoordinate[] uv_coordinates
string text
string mesh_resource
MeshFile mesh_file
bool mesh_use_embedded_materials
"""
MARKER_ARRAY = _msgdef(
    "visualization_msgs/Marker[] markers\n",
    ("visualization_msgs/Marker", MARKER), _HEADER, _TIME, _POSE, _POINT, _QUAT, _VECTOR, _COLOR,
    _DURATION,
    ("sensor_msgs/CompressedImage", "std_msgs/Header header\nstring format\nuint8[] data\n"),
    ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"),
    ("visualization_msgs/MeshFile", "string filename\nuint8[] data\n"))
METRICS = _msgdef("""\
# One state of the recorded trial (ldrt_msgs/msg/Metrics, docs/recording.md).
builtin_interfaces/Time stamp
uint32 trial
uint32 tick
float64 observation       # eq. 1 of this state: share of the targets within sr of a live robot
float64 coverage          # eq. 2 of this state: share of the arena inside the live robots' discs
float64 observation_mean  # percent: mean of observation over the states 1..tick
float64 coverage_mean     # percent: mean of coverage over the states 1..tick
string[] counter_names    # message counters so far in the trial (empty: counted per trial only)
int64[] counter_values
""", _TIME)
FAILURE = _msgdef("""\
# A robot failed or resumed (ldrt_msgs/msg/Failure; reasons: docs/protocol.md).
builtin_interfaces/Time stamp
uint32 trial
uint32 tick
uint32 robot
string reason             # disconnected, unresponsive, rejected; or resumed
string detail
""", _TIME)
TRIAL = _msgdef("""\
# The end of the recorded trial (ldrt_msgs/msg/Trial).
builtin_interfaces/Time stamp
uint32 trial
uint32 ticks              # ticks run (fewer than the scenario's steps if the mission stopped)
float64 observation       # percent, mean over the states 1..ticks (eq. 1)
float64 coverage          # percent (eq. 2)
string[] counter_names    # the trial's message counters (docs/protocol.md, "Message statistics")
int64[] counter_values
""", _TIME)

TYPES = {
    "/ldrt/robots": ("geometry_msgs/msg/PoseArray", POSE_ARRAY),
    "/ldrt/targets": ("geometry_msgs/msg/PoseArray", POSE_ARRAY),
    "/ldrt/markers": ("visualization_msgs/msg/MarkerArray", MARKER_ARRAY),
    "/ldrt/metrics": ("ldrt_msgs/msg/Metrics", METRICS),
    "/ldrt/failures": ("ldrt_msgs/msg/Failure", FAILURE),
    "/ldrt/trial": ("ldrt_msgs/msg/Trial", TRIAL),
}
# Marker namespaces of /ldrt/markers, one marker each.
SENSING, RADIO, LINKS, FAILED, ARENA = "sensing", "radio", "links", "failed", "arena"
_SPHERE_LIST, _LINE_STRIP, _LINE_LIST = 7, 4, 5


class _Cdr:
    """A CDR (XCDR1, little endian) payload as ROS 2 writes it: each primitive aligned to its
    size from the end of the 4-byte encapsulation header. Hand-written for the six types here:
    a generic encoder costs about 2 ms a tick, this about 0.05 ms."""

    __slots__ = ("b",)

    def __init__(self) -> None:
        self.b = bytearray(b"\x00\x01\x00\x00")

    def _align(self, size: int) -> None:
        self.b += bytes(-(len(self.b) - 4) % size)

    def pack(self, fmt: str, *values: Any) -> None:
        """Primitives of one size (``fmt`` a struct format without byte order)."""
        self._align(struct.calcsize(fmt.lstrip("0123456789")[0]))
        self.b += struct.pack("<" + fmt, *values)

    def string(self, text: str) -> None:
        data = text.encode()
        self.pack("I", len(data) + 1)
        self.b += data + b"\x00"

    def f64(self, values: np.ndarray) -> None:
        """float64s, contiguous (an empty array adds no padding, as a reader expects)."""
        if values.size:
            self._align(8)
            self.b += np.ascontiguousarray(values, dtype="<f8").tobytes()

    def header(self, ns: int, frame: str = FRAME) -> None:
        self.pack("iI", ns // 1_000_000_000, ns % 1_000_000_000)
        self.string(frame)

    def poses(self, xy: np.ndarray) -> None:
        """geometry_msgs/Pose[]: (x, y, 0) with the identity orientation."""
        rows = np.zeros((xy.shape[0], 7))
        rows[:, :2] = xy
        rows[:, 6] = 1.0
        self.pack("I", xy.shape[0])
        self.f64(rows)

    def points(self, xy: np.ndarray) -> None:
        """geometry_msgs/Point[] at z = 0."""
        rows = np.zeros((xy.shape[0], 3))
        rows[:, :2] = xy
        self.pack("I", xy.shape[0])
        self.f64(rows)

    def marker(self, ns: int, name: str, kind: int, xy: np.ndarray, scale, color) -> None:
        """visualization_msgs/Marker (ROS 2 Humble's fields) of ``kind`` through ``xy``."""
        # The fields before ``points`` are the same every tick but the stamp, and their
        # padding depends only on where the marker starts modulo 8: made once, stamp patched.
        start = len(self.b)
        key = (name, kind, tuple(scale), tuple(color), (start - 4) % 8)
        made = _MARKER_HEADS.get(key)
        if made is None:
            head = _Cdr()
            head.b += bytes((start - 4) % 8)
            offset = len(head.b)
            head._align(4)
            stamp_at = len(head.b) - offset
            head.header(0)
            head.string(name)
            head.pack("iii", 0, kind, 0)  # id, type, action ADD
            head.f64(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, *scale]))  # pose, scale
            head.pack("ffff", *color)
            head.pack("iI", 0, 0)  # lifetime 0: until replaced
            head.pack("?", False)  # frame_locked
            made = _MARKER_HEADS[key] = (bytes(head.b[offset:]), stamp_at)
        self.b += made[0]
        struct.pack_into("<iI", self.b, start + made[1], ns // 1_000_000_000, ns % 1_000_000_000)
        self.points(xy)
        self.b += _MARKER_TAIL

    def marker_tail(self) -> None:
        """The fields after ``points``, all empty: the same bytes in every marker (they hold
        nothing wider than 4 bytes, and ``points`` ends 4-aligned)."""
        self.pack("I", 0)  # colors
        self.string("")  # texture_resource
        self.header(0, "")  # texture: sensor_msgs/CompressedImage, empty
        self.string("")
        self.pack("I", 0)
        self.pack("I", 0)  # uv_coordinates
        self.string("")  # text
        self.string("")  # mesh_resource
        self.string("")  # mesh_file: filename, data
        self.pack("I", 0)
        self.pack("?", False)  # mesh_use_embedded_materials

    def counters(self, counters: Mapping[str, int]) -> None:
        """string[] counter_names, int64[] counter_values."""
        self.pack("I", len(counters))
        for name in counters:
            self.string(name)
        self.pack("I", len(counters))
        if counters:
            self.pack(f"{len(counters)}q", *(int(v) for v in counters.values()))


_MARKER_HEADS: dict[tuple, tuple[bytes, int]] = {}
_tail = _Cdr()
_tail.marker_tail()
_MARKER_TAIL = bytes(_tail.b[4:])


class Recording:
    """The MCAP file of trial ``trial`` of ``scenario``, written state by state.

    Call :meth:`state` for states 0, 1, ... (with :meth:`metrics` and :meth:`failure` as they
    come), then :meth:`end`; :meth:`close` finishes the file (summary section included).
    """

    def __init__(self, path: Path | str, scenario, *, engine: str, trial: int = 0,
                 config: Mapping[str, Any] | None = None) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self.s = scenario
        self.trial = trial
        self._file = open(self.path, "wb")
        try:
            # Uncompressed chunks: a chunk per tick is small, and compressing each costs more than it saves.
            self._writer = Writer(self._file, compression=CompressionType.NONE)
            self._writer.start(profile="ros2", library="ldrt-swarm")
            self._channels = {}
            for topic, (name, text) in TYPES.items():
                schema = self._writer.register_schema(name, "ros2msg", text.encode())
                self._channels[topic] = self._writer.register_channel(topic, "cdr", schema)
            self._writer.add_metadata("ldrt", {
                "schema_version": str(SCHEMA_VERSION), "engine": engine, "trial": str(trial),
                "dt": repr(float(scenario.dt)), "steps": str(scenario.steps),
                "config": json.dumps(dict(config or {}), sort_keys=True)})
            self._writer.flush()
        except BaseException:
            self._file.close()
            raise
        self._closed = False
        a = float(scenario.arena_size)
        self._arena = np.array([[0.0, 0.0], [a, 0.0], [a, a], [0.0, a], [0.0, 0.0]])

    def _ns(self, tick: int) -> int:
        return int(round(tick * self.s.dt * 1e9))

    def _write(self, topic: str, cdr: _Cdr, ns: int) -> None:
        self._writer.add_message(self._channels[topic], log_time=ns, data=bytes(cdr.b), publish_time=ns)

    def flush(self) -> None:
        """End the chunk in progress and write it out: the file reads back up to here."""
        self._writer.flush()

    def state(self, tick: int, robot_pos: np.ndarray, target_pos: np.ndarray,
              heard: tuple[np.ndarray, np.ndarray] | None = None, alive: np.ndarray | None = None,
              flush: bool = True) -> None:
        """State ``tick``: poses, discs, the links heard during tick ``tick`` (``heard`` =
        (requester, responder) arrays; None for the last state, which has no tick after it)."""
        ns = self._ns(tick)
        robots = np.asarray(robot_pos, dtype=np.float64)
        for topic, xy in (("/ldrt/robots", robots), ("/ldrt/targets", np.asarray(target_pos, dtype=np.float64))):
            cdr = _Cdr()
            cdr.header(ns)
            cdr.poses(xy)
            self._write(topic, cdr, ns)
        up = np.ones(robots.shape[0], dtype=bool) if alive is None else np.asarray(alive, dtype=bool)
        lines = np.empty((0, 2))
        if heard is not None and len(heard[0]):
            i, j = np.asarray(heard[0]), np.asarray(heard[1])
            lines = np.stack([robots[i], robots[j]], axis=1).reshape(-1, 2)
        sr, cr = 2.0 * self.s.sensing_radius, 2.0 * self.s.comm_radius
        cdr = _Cdr()
        cdr.pack("I", 5)
        cdr.marker(ns, SENSING, _SPHERE_LIST, robots[up], (sr, sr, 0.05), (0.2, 0.7, 0.3, 0.15))
        cdr.marker(ns, RADIO, _SPHERE_LIST, robots[up], (cr, cr, 0.02), (0.3, 0.4, 0.9, 0.06))
        cdr.marker(ns, LINKS, _LINE_LIST, lines, (0.3, 0.0, 0.0), (0.1, 0.2, 0.8, 0.9))
        cdr.marker(ns, FAILED, _SPHERE_LIST, robots[~up], (2.0, 2.0, 2.0), (0.9, 0.1, 0.1, 1.0))
        cdr.marker(ns, ARENA, _LINE_STRIP, self._arena, (0.5, 0.0, 0.0), (0.3, 0.3, 0.3, 1.0))
        self._write("/ldrt/markers", cdr, ns)
        if flush:
            self.flush()

    def metrics(self, tick: int, observation: float, coverage: float, observation_mean: float,
                coverage_mean: float, counters: Mapping[str, int] | None = None) -> None:
        """Eqs. 1-2 of state ``tick`` (fractions) and their running means (percent)."""
        ns = self._ns(tick)
        cdr = _Cdr()
        cdr.pack("iIII", ns // 1_000_000_000, ns % 1_000_000_000, self.trial, tick)
        cdr.pack("dddd", observation, coverage, observation_mean, coverage_mean)
        cdr.counters(counters or {})
        self._write("/ldrt/metrics", cdr, ns)

    def failure(self, event: Mapping[str, Any]) -> None:
        """A failure event of the broker's (robot, reason, detail, trial, tick, ...)."""
        ns = self._ns(int(event["tick"]))
        cdr = _Cdr()
        cdr.pack("iIIII", ns // 1_000_000_000, ns % 1_000_000_000, int(event["trial"]),
                 int(event["tick"]), int(event["robot"]))
        cdr.string(str(event["reason"]))
        cdr.string(str(event.get("detail", "")))
        self._write("/ldrt/failures", cdr, ns)

    def end(self, ticks: int, observation: float, coverage: float,
            counters: Mapping[str, int]) -> None:
        """The trial's end: ``ticks`` run, its means (percent) and its message counters."""
        ns = self._ns(ticks)
        cdr = _Cdr()
        cdr.pack("iIII", ns // 1_000_000_000, ns % 1_000_000_000, self.trial, ticks)
        cdr.pack("dd", observation, coverage)
        cdr.counters(counters)
        self._write("/ldrt/trial", cdr, ns)
        self.flush()

    def close(self) -> None:
        """Finish the file (its summary section and footer) and close it."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def write_trial(path: Path | str, scenario, *, engine: str, robot_track: np.ndarray,
                target_track: np.ndarray, observation: np.ndarray, coverage: np.ndarray,
                heard: np.ndarray, counters: Mapping[str, int], trial: int = 0,
                config: Mapping[str, Any] | None = None) -> Path:
    """Write a trial recorded whole (the ideal engine's): tracks float[steps+1, n|m, 2], the
    per-state series float[steps], ``heard`` bool[steps, n, n] (world.links.replay_links)."""
    steps = observation.shape[0]
    obs_mean = 100.0 * np.cumsum(observation) / np.arange(1, steps + 1)
    cov_mean = 100.0 * np.cumsum(coverage) / np.arange(1, steps + 1)
    with Recording(path, scenario, engine=engine, trial=trial, config=config) as rec:
        for t in range(steps + 1):
            pairs = np.nonzero(heard[t]) if t < steps else None
            rec.state(t, robot_track[t], target_track[t], heard=pairs, flush=False)
            if t >= 1:
                rec.metrics(t, observation[t - 1], coverage[t - 1], obs_mean[t - 1], cov_mean[t - 1])
            rec.flush()
        rec.end(steps, 100.0 * float(observation.mean()), 100.0 * float(coverage.mean()), counters)
    return Path(path)


def read_recording(path: Path | str, topics: Sequence[str] | None = None) -> Iterator[tuple[str, int, Any]]:
    """(topic, log time ns, decoded ROS 2 message) of every message in file order, reading the
    file as a stream: a file cut short (a killed run) gives what it has up to its last
    complete chunk, without raising."""
    from struct import error as StructError

    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics,
                                                                             log_time_order=False):
                yield channel.topic, message.log_time, decoded
        except (McapError, EOFError, ValueError, StructError):
            # the end of a cut file (a record header cut short fails in struct.unpack): what
            # came before is complete
            return
