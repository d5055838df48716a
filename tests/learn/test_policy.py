"""The policy file: round trip, one-line refusals, and the forward pass it documents."""

import numpy as np
import pytest

from learn.batch import BatchedWorlds
from swarm.features import observation_size
from swarm.policy import PolicyError, load_policy, new_policy, parameter_count, save_policy
from world.config import Scenario


def random_policy(kt=2, kr=3, hidden=(8, 5), seed=0, activation="tanh"):
    sizes = [observation_size(kt, kr), *hidden, 2]
    params = np.random.default_rng(seed).normal(0, 0.5, parameter_count(sizes))
    return new_policy(sizes, activation, kt, kr, params)


def numpy_forward(policy, row, force_max):
    """The documented MLP in plain numpy (BLAS): equal to the compiled pass to rounding."""
    sizes, x, offset = policy.sizes.tolist(), row, 0
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        w = policy.params[offset:offset + a * b].reshape(a, b)
        bias = policy.params[offset + a * b:offset + a * b + b]
        offset += a * b + b
        x = x @ w + bias
        last = k == len(sizes) - 2
        x = np.tanh(x) if last or policy.activation == 0 else np.maximum(x, 0.0)
    return force_max * x


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_round_trip_and_the_forward_pass_is_the_documented_mlp(tmp_path, activation):
    policy = random_policy(activation=activation)
    save_policy(tmp_path / "p.npz", policy)
    back = load_policy(tmp_path / "p.npz")
    assert np.array_equal(back.params, policy.params) and np.array_equal(back.sizes, policy.sizes)
    assert (back.activation, back.max_targets, back.max_neighbours) == (policy.activation, 2, 3)
    s = Scenario(robots=4, targets=3, duration=20)
    env = BatchedWorlds(s, 2, max_targets=2, max_neighbours=3)
    env.reset(seed=4)
    forces = env.policy_forces(back)
    expected = numpy_forward(back, env.obs.reshape(-1, env.observation_size), env.force_max)
    assert np.allclose(forces.reshape(-1, 2), expected, rtol=1e-12, atol=1e-12)
    assert np.abs(forces).max() <= env.force_max


def test_bad_policy_files_get_one_line(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(PolicyError, match="cannot read policy file"):
        load_policy(tmp_path / "junk.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(PolicyError, match="has no 'format': not a policy file"):
        load_policy(tmp_path / "other.npz")
    env = BatchedWorlds(Scenario(robots=4, targets=3, duration=5), 1)
    env.reset()
    with pytest.raises(PolicyError, match="the policy takes 17 inputs, the observation has 32"):
        env.policy_forces(random_policy(kt=2, kr=1))
