"""--record run.mcap: the MCAP file read back with mcap's reader and the ROS 2 decoder.

Every robot's and target's pose at every tick equals the run's own record, on the ideal
engine and on the networked one (which equals the ideal run); a file cut short reads back up
to its last complete tick.
"""

import asyncio
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from cli import main
from runtime.local import run_in_process
from runtime.recording import TOPICS, Recording, read_recording
from tests.processes import descendants
from world.config import scenario_from_dict
from world.engine import run_ideal
from world.links import replay_links

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = scenario_from_dict({"robots": 4, "targets": 3, "duration": 25, "seed": 3, "network": {"loss": 0.2}})


def states(path) -> dict[str, dict[int, object]]:
    """topic -> {tick: decoded message}, read as a stream (a cut file too)."""
    out: dict[str, dict[int, object]] = {topic: {} for topic in TOPICS}
    for topic, ns, message in read_recording(path):
        tick = round(ns / 1e9 / SCENARIO.dt)
        assert tick not in out[topic], f"{topic} twice at tick {tick}"
        out[topic][tick] = message
    return out


def xy(pose_array) -> np.ndarray:
    return np.array([[p.position.x, p.position.y] for p in pose_array.poses])


def links(marker_array) -> np.ndarray:
    (marker,) = [m for m in marker_array.markers if m.ns == "links"]
    return np.array([[p.x, p.y] for p in marker.points]).reshape(-1, 2, 2)


def check_against(path, robot_track, target_track, observation, ticks=None):
    """Every state in the file equals the record; returns how many states it has."""
    got = states(path)
    ticks = len(got["/ldrt/robots"]) if ticks is None else ticks
    assert sorted(got["/ldrt/robots"]) == list(range(ticks))  # a prefix of the run, no gap
    heard, _ = replay_links(SCENARIO, 0, robot_track)
    for t in range(ticks):
        assert np.array_equal(xy(got["/ldrt/robots"][t]), robot_track[t]), t
        assert np.array_equal(xy(got["/ldrt/targets"][t]), target_track[t]), t
        assert t in got["/ldrt/markers"]  # a state is written whole or not at all
        if t < SCENARIO.steps:
            i, j = np.nonzero(heard[t])
            expected = np.stack([robot_track[t][i], robot_track[t][j]], axis=1)
            assert np.array_equal(links(got["/ldrt/markers"][t]), expected), t
        if t >= 1:
            assert got["/ldrt/metrics"][t].observation == observation[t - 1]
    return ticks, got


def test_an_ideal_mission_records_every_pose_of_trial_0(tmp_path):
    path = tmp_path / "run.mcap"
    assert main(["--engine", "ideal", "--robots", "4", "--targets", "3", "--duration", "25",
                 "--seed", "3", "--loss", "0.2", "--trials", "2", "--no-progress", "--no-snapshot",
                 "--out", str(tmp_path / "out"), "--record", str(path)]) == 0
    run = run_ideal(SCENARIO.replace(trials=1), record=True)
    ticks, got = check_against(path, run.robot_positions[0], run.target_positions[0],
                               run.observation_series[0])
    assert ticks == SCENARIO.steps + 1
    (end,) = got["/ldrt/trial"].values()
    assert end.ticks == SCENARIO.steps and end.observation == 100 * run.observation_series[0].mean()
    assert dict(zip(end.counter_names, end.counter_values, strict=True)) == {
        name: int(v[0]) for name, v in run.messages.items()}
    # A seeking reader (the summary section, as Foxglove uses it) gives the same messages.
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert {c.topic for c in reader.get_summary().channels.values()} == set(TOPICS)
        schemas = {s.name: s.encoding for s in reader.get_summary().schemas.values()}
        assert schemas["geometry_msgs/msg/PoseArray"] == "ros2msg"
        assert schemas["visualization_msgs/msg/MarkerArray"] == "ros2msg"
        poses = [m for _, c, _, m in reader.iter_decoded_messages(topics=["/ldrt/robots"])]
    assert [xy(p).tolist() for p in poses] == run.robot_positions[0].tolist()


def test_a_networked_run_records_the_same_poses_as_the_ideal_engine(tmp_path):
    path = tmp_path / "net.mcap"
    with Recording(path, SCENARIO, engine="networked, virtual clock") as rec:
        broker = asyncio.run(run_in_process(SCENARIO, robots_per_node=2, recording=rec,
                                                   step_timeout=60.0))
    record = broker.trials[0]
    run = run_ideal(SCENARIO.replace(trials=1), record=True)
    assert np.array_equal(record.robot_positions, run.robot_positions[0])  # networked == ideal
    ticks, got = check_against(path, record.robot_positions, record.target_positions,
                               record.observation_series)
    assert ticks == SCENARIO.steps + 1
    last = got["/ldrt/metrics"][SCENARIO.steps]
    counters = dict(zip(last.counter_names, last.counter_values, strict=True))
    assert counters["requests_in_range"] == run.messages["requests_in_range"][0]
    assert counters["requests_lost"] == run.messages["requests_lost"][0]


def test_a_file_cut_short_reads_up_to_its_last_complete_tick(tmp_path):
    path = tmp_path / "run.mcap"
    run = run_ideal(SCENARIO.replace(trials=1), record=True)
    from experiments.missions import record_ideal_trial

    record_ideal_trial(SCENARIO, path)
    data = path.read_bytes()
    seen = set()
    for share in (0.2, 0.4, 0.6, 0.8, 0.97):  # the first ~10 % are the schemas
        cut = tmp_path / f"cut-{share}.mcap"
        cut.write_bytes(data[:int(len(data) * share)])  # no summary, no footer, a chunk cut in two
        ticks, _ = check_against(cut, run.robot_positions[0], run.target_positions[0],
                                 run.observation_series[0])
        assert 0 < ticks <= SCENARIO.steps + 1
        seen.add(ticks)
    assert len(seen) == 5  # each cut keeps more ticks: the file is written tick by tick


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_a_killed_broker_leaves_a_readable_file(tmp_path):
    """launch.py --record, the broker writing; SIGKILL to the broker in the middle of the run."""
    path = tmp_path / "run.mcap"
    proc = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "--robots", "4", "--targets",
                             "3", "--duration", "2000", "--seed", "3", "--loss", "0.2", "--no-progress",
                             "--no-snapshot", "--out", str(tmp_path / "out"), "--record", str(path)],
                            cwd=ROOT, stderr=subprocess.DEVNULL)
    try:
        until = time.monotonic() + 90
        while time.monotonic() < until and (not path.exists() or path.stat().st_size < 100_000):
            time.sleep(0.1)
        assert path.exists() and path.stat().st_size >= 100_000, "the broker wrote nothing"
        (broker,) = [pid for pid in descendants(proc.pid)
                     if b"broker" in open(f"/proc/{pid}/cmdline", "rb").read().split(b"\0")]
        os.kill(broker, signal.SIGKILL)  # no chance to finish the file
        assert proc.wait(30) == 1
    finally:
        proc.kill()
        proc.wait(10)
    long = SCENARIO.replace(duration=2000)
    run = run_ideal(long.replace(trials=1), record=True)
    got = states(path)
    ticks = len(got["/ldrt/robots"])
    assert 10 < ticks < long.steps
    assert sorted(got["/ldrt/robots"]) == list(range(ticks))
    for t in range(ticks):
        assert np.array_equal(xy(got["/ldrt/robots"][t]), run.robot_positions[0][t]), t


def test_the_foxglove_layout_shows_topics_and_fields_the_file_has():
    import json
    import re

    from runtime.recording import METRICS

    layout = json.loads((ROOT / "docs" / "recording-foxglove-layout.json").read_text())
    panels = layout["configById"]
    three_d = next(v for k, v in panels.items() if k.startswith("3D!"))
    assert set(three_d["topics"]) <= set(TOPICS) and "/ldrt/markers" in three_d["topics"]
    fields = set(re.findall(r"^float64 (\w+)", METRICS, re.M))
    plotted = [p["value"] for k, v in panels.items() if k.startswith("Plot!") for p in v["paths"]]
    assert plotted and all(v.split(".", 1)[0] == "/ldrt/metrics" and v.split(".", 1)[1] in fields
                           for v in plotted)
    shown = json.dumps(layout["layout"])
    assert all(name in shown for name in panels)  # every panel is placed
