"""Gymnasium views of the batched worlds: a vector env over every robot of B worlds, and a
single-robot env (the one Gymnasium's env checker takes).

:class:`TrackingVectorEnv` is parameter sharing as a Gymnasium ``VectorEnv``: its B x n
sub-environments are the robots of B worlds (robot i of world b is sub-environment b n + i),
observation (B n, D), action (B n, 2), reward (B n,). Every world's episode ends at the
mission's last tick (truncation); the next ``step`` then starts the next episodes and returns
their first observations with reward 0 (Gymnasium's next-step autoreset).

:class:`SingleRobotEnv` lets one robot learn among teammates that follow the scenario's
strategy (its scripted force, world.engine.scripted_force).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from learn.batch import BatchedWorlds
from world.config import ConfigError, Scenario


class TrackingVectorEnv(gymnasium.vector.VectorEnv):
    """B worlds x n robots as one Gymnasium vector env (keywords: BatchedWorlds')."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, scenario: Scenario | None = None, batch: int = 1, **options: Any) -> None:
        self.world = BatchedWorlds(scenario or Scenario(), batch, **options)
        n, d, f = self.world.robots, self.world.observation_size, self.world.force_max
        self.num_envs = batch * n
        self.single_observation_space = spaces.Box(-1.0, 1.0, (d,), np.float64)
        self.single_action_space = spaces.Box(-f, f, (2,), np.float64)
        self.observation_space = spaces.Box(-1.0, 1.0, (self.num_envs, d), np.float64)
        self.action_space = spaces.Box(-f, f, (self.num_envs, 2), np.float64)
        self.render_mode = None
        self._ended = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Episode 0 of ``seed`` (world b: trial b), or the next episodes."""
        obs = self.world.reset(seed)
        self._ended = False
        return obs.reshape(self.num_envs, -1).copy(), {}

    def step(self, actions):
        """One tick of every world; (obs, rewards, terminations, truncations, infos), batch first."""
        if self._ended:
            obs, _ = self.reset()
            zeros = np.zeros(self.num_envs, dtype=bool)
            return obs, np.zeros(self.num_envs), zeros, zeros.copy(), {}
        w = self.world
        obs, rewards, done = w.step(np.asarray(actions, dtype=np.float64).reshape(w.batch, w.robots, 2))
        self._ended = done
        return (obs.reshape(self.num_envs, -1).copy(), rewards.reshape(-1).copy(),
                np.zeros(self.num_envs, dtype=bool), np.full(self.num_envs, done), {})


class SingleRobotEnv(gymnasium.Env):
    """Robot ``robot`` of one world learns; the others apply the scenario's strategy."""

    metadata = {"render_modes": []}

    def __init__(self, scenario: Scenario | None = None, robot: int = 0, **options: Any) -> None:
        self.world = BatchedWorlds(scenario or Scenario(), 1, **options)
        if not isinstance(robot, int) or not 0 <= robot < self.world.robots:
            raise ConfigError(f"robot must be an integer in [0, {self.world.robots - 1}], got {robot!r}")
        self.robot = robot
        f = self.world.force_max
        self.observation_space = spaces.Box(-1.0, 1.0, (self.world.observation_size,), np.float64)
        self.action_space = spaces.Box(-f, f, (2,), np.float64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Episode 0 of ``seed`` or the next one; (observation, info)."""
        super().reset(seed=seed)
        obs = self.world.reset(seed)
        return obs[0, self.robot].copy(), {}

    def step(self, action):
        """(observation, reward, terminated, truncated, info) of one tick."""
        forces = self.world.scripted_forces().copy()
        forces[0, self.robot] = np.asarray(action, dtype=np.float64)
        obs, rewards, done = self.world.step(forces)
        return obs[0, self.robot].copy(), float(rewards[0, self.robot]), False, done, {}
