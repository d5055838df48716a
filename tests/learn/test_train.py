"""The evolution strategy improves its objective on a fixed seed, resumes exactly, and the
command writes the policy, the curve and its figure."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from learn.train import TrainConfig, initial_parameters, policy_score, train
from swarm.policy import load_policy, new_policy
from world.config import ConfigError, Scenario

ROOT = Path(__file__).resolve().parents[2]
S = Scenario(robots=3, targets=3, duration=40.0, arena_size=60.0, seed=4)
CONFIG = TrainConfig(iterations=12, population=6, episodes=2, hidden=(8,), sigma=0.2, learning_rate=0.1,
                     max_targets=2, max_neighbours=2, seed=1)


@pytest.mark.slow
def test_training_improves_its_objective_on_a_fixed_seed(tmp_path):
    policy, curve = train(S, CONFIG, tmp_path, progress=False)
    assert len(curve.centre) == CONFIG.iterations
    # on the same held-out trials: the learner's starting point against the trained policy
    initial = new_policy(policy.sizes, "tanh", 2, 2, initial_parameters(policy.sizes.tolist(), CONFIG.seed))
    held = np.arange(1000, 1016)
    before, after = policy_score(S, initial, held).mean(), policy_score(S, policy, held).mean()
    assert after > before + 0.02, (before, after)


def msgspec_replace(c, **changes):
    import msgspec

    return msgspec.structs.replace(c, **changes)


def test_a_resumed_run_ends_where_an_uninterrupted_one_does(tmp_path):
    short = msgspec_replace(CONFIG, iterations=3, population=2, episodes=1)
    whole, _ = train(S, short, tmp_path / "whole", progress=False)

    class Stop(Exception):
        pass

    def stop_after_two(k):
        if k == 1:
            raise Stop

    with pytest.raises(Stop):
        train(S, short, tmp_path / "cut", progress=False, on_iteration=stop_after_two)
    resumed, curve = train(S, short, tmp_path / "cut", resume=True, progress=False)
    assert np.array_equal(resumed.params, whole.params) and len(curve.centre) == 3
    with pytest.raises(ConfigError, match="cannot resume from .* other settings"):
        train(S.replace(robots=4), short, tmp_path / "cut", resume=True, progress=False)


def test_train_command_writes_policy_curve_and_figure(tmp_path):
    out = tmp_path / "es"
    run = subprocess.run([sys.executable, str(ROOT / "launch.py"), "train", "--out", str(out), "--robots", "3",
                          "--targets", "2", "--duration", "10", "--iterations", "2", "--population", "2",
                          "--episodes", "1", "--hidden", "4", "--no-progress"],
                         capture_output=True, text=True, timeout=240, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary["iterations"] == 2
    policy = load_policy(out / "policy.npz")
    assert policy.sizes.tolist()[1:] == [4, 2]
    assert (out / "learning_curve.png").stat().st_size > 0 and len((out / "curve.csv").read_text().splitlines()) == 3


@pytest.mark.parametrize("args, fragment", [
    (["--iterations", "0"], "--iterations must be an integer >= 1, got 0"),
    (["--hidden", "a,b"], "--hidden takes layer widths separated by commas"),
    (["--loss", "2"], "network.loss must be a probability in [0, 1], got 2.0"),
    (["--max-targets", "9", "--targets", "3"], "--max-targets must be an integer in [0, 3], got 9"),
])
def test_bad_train_settings_get_one_line_and_exit_2(args, fragment, tmp_path):
    run = subprocess.run([sys.executable, str(ROOT / "launch.py"), "train", "--out", str(tmp_path / "x"), *args],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(lines) == 1 and fragment in lines[0], run.stderr
