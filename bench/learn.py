"""Benchmark of the learning environment: ``python -m bench.learn``.

Times (1) the PettingZoo ParallelEnv at n = m = 6: env-steps per second (one ``step`` of the six
agents' dict of forces; random forces drawn beforehand), beside its floor: the same ``step``
with the engine taken out (the same dicts built from arrays already there), what Python alone
costs; and (2) the batched API (learn.batch.BatchedWorlds) at B = 1024 worlds, n = m = 6:
agent-steps per second (robots x worlds x ticks), each step computing eq. 1 (the reward) of
every world and gathering every robot's observation row, with the forces given (the worlds on
numba's threads, the default at this B, and one after the other) and with the forces computed
by a 16-unit MLP policy in the same loop. Each rate is given per second of wall time and per second of this process's
CPU time (on a machine shared with other work the second is the steadier), each the best of
``--repeat`` runs. Prints a Markdown table; the first call of each pays numba's compilation or
cache load and is not timed.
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


class _NoEngine:
    """A ParallelEnv's world with the engine taken out: ``step`` hands back the arrays it holds."""

    def __init__(self, world: BatchedWorlds) -> None:
        self.obs, self.rewards = world.obs, world.rewards

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        return self.obs, self.rewards, False


REPEAT = 3


def _timed(run, count: int) -> tuple[float, float]:
    """(count / wall seconds, count / CPU seconds) of run(), each the best of REPEAT runs."""
    walls, cpus = [], []
    for _ in range(REPEAT):
        wall, cpu = time.perf_counter(), time.process_time()
        run()
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return count / min(walls), count / min(cpus)


def parallel_env_rate(steps: int, engine: bool = True) -> tuple[float, float]:
    """Env-steps/s (wall, CPU) of the ParallelEnv (n = m = 6, the paper's defaults); without
    ``engine``, of the same step's Python alone (its floor)."""
    env = TrackingParallelEnv(Scenario(duration=float(steps + 1)))
    rng = np.random.default_rng(0)
    actions = [{a: rng.uniform(-3, 3, 2) for a in env.possible_agents} for _ in range(steps)]
    env.reset(seed=0)
    env.step(actions[0])  # compile or load
    env.reset(seed=0)
    if not engine:
        env.world = _NoEngine(env.world)

    def run() -> None:
        if engine:
            env.reset(seed=0)  # the same episode each time
        for k in range(steps):
            env.step(actions[k])

    return _timed(run, steps)


def batched_rate(batch: int, steps: int, policy: bool, threads: bool | None = None) -> tuple[float, float]:
    """Agent-steps/s (wall, CPU) of BatchedWorlds (n = m = 6) with given forces, or a policy's."""
    s = Scenario(duration=float(steps + 1))
    worlds = BatchedWorlds(s, batch, threads=threads)
    forces = np.random.default_rng(0).uniform(-3, 3, (batch, s.robots, 2))
    sizes = [worlds.observation_size, 16, 2]
    mlp = new_policy(sizes, "tanh", worlds.max_targets, worlds.max_neighbours,
                     np.random.default_rng(0).normal(0, 0.3, parameter_count(sizes)))
    worlds.reset(seed=0)
    worlds.step(worlds.policy_forces(mlp) if policy else forces)  # compile or load

    def run() -> None:
        worlds.reset(seed=0)
        for _ in range(steps - 1):
            worlds.step(worlds.policy_forces(mlp) if policy else forces)

    return _timed(run, batch * s.robots * (steps - 1))


def main(argv: list[str] | None = None) -> int:
    """Print the benchmark table."""
    p = argparse.ArgumentParser(prog="python -m bench.learn", description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=5000, help="ParallelEnv steps timed (default 5000)")
    p.add_argument("--batch", type=int, default=1024, help="worlds of the batched API (default 1024)")
    p.add_argument("--batch-steps", type=int, default=200, help="batched ticks timed (default 200)")
    p.add_argument("--repeat", type=int, default=3, help="runs of each, the best reported (default 3)")
    args = p.parse_args(argv)
    global REPEAT
    REPEAT = args.repeat
    for name in ("steps", "batch", "batch_steps", "repeat"):
        least = 1 if name == "repeat" else 2
        if getattr(args, name) < least:
            p.error(f"--{name.replace('_', '-')} must be an integer >= {least}, got {getattr(args, name)}")
    print(f"python {platform.python_version()}, numba {numba.__version__}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f}")
    print()
    print("| what | n = m | rate (wall) | rate (CPU) |")
    print("| --- | --- | --- | --- |")
    wall, cpu = parallel_env_rate(args.steps)
    print(f"| ParallelEnv (B = 1), env-steps/s | 6 | {wall:,.0f} | {cpu:,.0f} |")
    wall, cpu = parallel_env_rate(args.steps, engine=False)
    print(f"| ParallelEnv's floor: the same step without the engine, env-steps/s | 6 | {wall:,.0f} | {cpu:,.0f} |")
    label = f"batched API, B = {args.batch}, eq. 1 every step"
    for policy, threads, what in ((False, None, f"forces given (on numba's {numba.get_num_threads()} threads)"),
                                  (False, False, "forces given, threads=False (one loop)"),
                                  (True, None, "forces from a 16-unit MLP")):
        wall, cpu = batched_rate(args.batch, args.batch_steps, policy, threads)
        print(f"| {label}, {what}: agent-steps/s | 6 | {wall / 1e6:.2f} M | {cpu / 1e6:.2f} M |")
    print()
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
