"""Benchmark of the learning environment: ``python -m bench.learn``.

Times (1) the PettingZoo ParallelEnv at n = m = 6: env-steps per second (one ``step`` of the six
agents' dict of forces; random forces drawn beforehand), and (2) the batched API
(learn.batch.BatchedWorlds) at B = 1024 worlds, n = m = 6: agent-steps per second (robots x
worlds x ticks), each step computing eq. 1 (the reward) of every world and gathering every
robot's observation row, with the forces given (and, on a second line, with the forces
computed by a 16-unit MLP policy in the same loop). Prints a Markdown table; the first call of
each pays numba's compilation or cache load and is not timed.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numba
import numpy as np

from learn.batch import BatchedWorlds
from learn.env import TrackingParallelEnv
from swarm.policy import new_policy, parameter_count
from world.config import Scenario


def parallel_env_rate(steps: int) -> float:
    """Env-steps/s of the ParallelEnv (n = m = 6, the paper's defaults)."""
    env = TrackingParallelEnv(Scenario(duration=float(steps)))
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-3, 3, 2) for a in env.possible_agents} for _ in range(steps)]
    env.reset(seed=0)
    env.step(actions[0])
    env.reset(seed=0)
    start = time.perf_counter()
    for k in range(steps):
        env.step(actions[k])
    return steps / (time.perf_counter() - start)


def batched_rate(batch: int, steps: int, policy: bool) -> float:
    """Agent-steps/s of BatchedWorlds (n = m = 6) with given forces, or a policy's."""
    s = Scenario(duration=float(steps + 1))
    worlds = BatchedWorlds(s, batch)
    forces = np.random.default_rng(0).uniform(-3, 3, (batch, s.robots, 2))
    sizes = [worlds.observation_size, 16, 2]
    mlp = new_policy(sizes, "tanh", worlds.max_targets, worlds.max_neighbours,
                     np.random.default_rng(0).normal(0, 0.3, parameter_count(sizes)))
    worlds.reset(seed=0)
    worlds.step(worlds.policy_forces(mlp) if policy else forces)  # compile or load
    start = time.perf_counter()
    for _ in range(steps - 1):
        worlds.step(worlds.policy_forces(mlp) if policy else forces)
    return batch * s.robots * (steps - 1) / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table."""
    p = argparse.ArgumentParser(prog="python -m bench.learn", description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=2000, help="ParallelEnv steps timed (default 2000)")
    p.add_argument("--batch", type=int, default=1024, help="worlds of the batched API (default 1024)")
    p.add_argument("--batch-steps", type=int, default=100, help="batched ticks timed (default 100)")
    args = p.parse_args(argv)
    print(f"python {platform.python_version()}, numba {numba.__version__}, {os.cpu_count()} cores, "
          f"{numba.get_num_threads()} numba threads, load average {os.getloadavg()[0]:.2f}")
    print()
    print("| what | n = m | rate |")
    print("| --- | --- | --- |")
    print(f"| ParallelEnv (B = 1), env-steps/s | 6 | {parallel_env_rate(args.steps):,.0f} |")
    for policy in (False, True):
        rate = batched_rate(args.batch, args.batch_steps, policy)
        label = "forces from a 16-unit MLP" if policy else "forces given"
        print(f"| batched API, B = {args.batch}, eq. 1 every step, {label}: agent-steps/s | 6 | {rate / 1e6:.2f} M |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
