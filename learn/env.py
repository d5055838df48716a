"""The PettingZoo ``ParallelEnv`` over one world of the ideal engine (learn.batch, B = 1).

Agents ``robot_0 .. robot_{n-1}``; per agent the observation row of swarm.features (a Box in
[-1, 1], float64), the action a 2-D force (a Box in [-F_max, F_max]^2, F_max = v_max / dt; capped
at F_max in norm and applied by eqs. 10-14 like any strategy's force), the reward eq. 1 of the
state after the step, shared (options in learn.batch.BatchedWorlds). The episode is truncated
at the mission's last tick, when every agent leaves ``agents``; robots never fail in the ideal
model, so none leaves earlier and nothing terminates. ``reset(seed=s)`` starts episode 0 of
seed s = trial 0 of seed s (world.seeding), each later ``reset()`` the next trial.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from learn.batch import BatchedWorlds
from world.config import Scenario


def agent_name(i: int) -> str:
    """The PettingZoo name of robot i."""
    return f"robot_{i}"


class TrackingParallelEnv(ParallelEnv):
    """Multi-robot multi-target tracking under the scenario's network model (docs/rl.md).

    ``scenario``: every field as run_ideal takes it (validated the same way); the keywords are
    learn.batch.BatchedWorlds'.
    """

    metadata = {"name": "ldrt_tracking_v0", "render_modes": []}

    def __init__(self, scenario: Scenario | None = None, **options: Any) -> None:
        self.world = BatchedWorlds(scenario or Scenario(), 1, **options)
        s = self.world.scenario
        self.possible_agents = [agent_name(i) for i in range(s.robots)]
        self.agents: list[str] = []
        self.render_mode = None
        d = self.world.observation_size
        f = self.world.force_max
        self._obs_space = {a: spaces.Box(-1.0, 1.0, (d,), np.float64) for a in self.possible_agents}
        self._act_space = {a: spaces.Box(-f, f, (2,), np.float64) for a in self.possible_agents}
        self._actions = np.zeros((1, s.robots, 2))

    def observation_space(self, agent: str) -> spaces.Box:
        """The Box of one agent's observation row (swarm.features)."""
        return self._obs_space[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The Box of one agent's force."""
        return self._act_space[agent]

    def _observations(self) -> dict[str, np.ndarray]:
        # one copy of the (n, D) rows, the agents' entries views of it
        return dict(zip(self.possible_agents, self.world.obs[0].copy(), strict=True))

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start episode 0 of ``seed`` (a trial of world.seeding), or the next episode."""
        self.world.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        """One tick with every agent's force (a missing agent pushes with zero force)."""
        forces = self._actions[0]
        for i, a in enumerate(self.possible_agents):
            force = actions.get(a)
            if force is None:
                forces[i] = 0.0
            else:
                forces[i] = force
        _, rewards, done = self.world.step(self._actions)
        # Robots never fail, so until the mission ends every possible agent is in agents.
        agents = self.possible_agents
        obs = self._observations()
        rew = dict(zip(agents, rewards[0].tolist(), strict=True))
        terminations = dict.fromkeys(agents, False)
        truncations = dict.fromkeys(agents, done)
        infos = {a: {} for a in agents}
        if done:
            self.agents = []
        return obs, rew, terminations, truncations, infos

    def state(self) -> np.ndarray:
        """The world's positions (robots then targets), flattened (PettingZoo's global state)."""
        st = self.world.state
        return np.concatenate([st.robot_pos[0].ravel(), st.target_pos[0].ravel()])

    def close(self) -> None:
        """Nothing to release."""
