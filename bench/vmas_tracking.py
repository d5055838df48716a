"""The learning benchmark's scenario written in VMAS, timed on CPU: ``python bench/vmas_tracking.py``.

Not part of the project's install (VMAS pulls in torch): run it by hand in its own venv,

    python3 -m venv /tmp/vmas-venv && /tmp/vmas-venv/bin/pip install torch==2.13.0 vmas
    /tmp/vmas-venv/bin/python bench/vmas_tracking.py --batch 1024 --steps 100

The scenario is bench.learn's: n = m = 6 in a 100 m square arena, robots point masses with
v_max = 3 m/s driven by a force (dt = 1 s, no drag), targets on straight lines at 2 m/s
reflected at the walls, and each step's reward eq. 1 (the share of targets within sr = 15 m of
some robot), shared. Each robot observes its position and velocity and the relative positions
of the targets within sr (masked), as in bench.learn. VMAS has no network model, so there are no
neighbours' reports. Prints agent-steps per second (robots x worlds x steps).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import torch
import vmas
from vmas import make_env
from vmas.simulator.core import Agent, Landmark, Sphere, World
from vmas.simulator.scenario import BaseScenario

N = M = 6
HALF = 50.0  # VMAS arenas are [-semidim, semidim]
SR, V_MAX, TARGET_SPEED = 15.0, 3.0, 2.0


class Tracking(BaseScenario):
    """Robots track moving targets; reward eq. 1 every step."""

    def make_world(self, batch_dim: int, device: torch.device, **kwargs) -> World:
        world = World(batch_dim, device, dt=1.0, substeps=1, drag=0.0, x_semidim=HALF, y_semidim=HALF)
        for i in range(N):
            world.add_agent(Agent(name=f"robot_{i}", collide=False, shape=Sphere(0.5), max_speed=V_MAX,
                                  u_range=V_MAX, u_multiplier=1.0))
        for l in range(M):
            world.add_landmark(Landmark(name=f"target_{l}", collide=False, movable=False, shape=Sphere(0.5)))
        self.target_vel = torch.zeros(batch_dim, M, 2, device=device)
        self.team = torch.zeros(batch_dim, device=device)
        return world

    def reset_world_at(self, env_index=None):
        b = self.world.batch_dim
        rows = slice(None) if env_index is None else slice(env_index, env_index + 1)
        k = b if env_index is None else 1
        dev = self.world.device
        for agent in self.world.agents:
            agent.set_pos(torch.empty(k, 2, device=dev).uniform_(-HALF, HALF), batch_index=env_index)
            agent.set_vel(torch.zeros(k, 2, device=dev), batch_index=env_index)
        heading = torch.empty(k, M, device=dev).uniform_(-torch.pi, torch.pi)
        self.target_vel[rows] = TARGET_SPEED * torch.stack([heading.cos(), heading.sin()], -1)
        for landmark in self.world.landmarks:
            landmark.set_pos(torch.empty(k, 2, device=dev).uniform_(-HALF, HALF), batch_index=env_index)

    def post_step(self):
        # the targets move (straight lines, mirror reflection at the walls) and eq. 1 of the new state
        pos = torch.stack([t.state.pos for t in self.world.landmarks], 1) + self.target_vel * self.world.dt
        over = pos.abs() > HALF
        pos = torch.where(over, pos.sign() * (2 * HALF) - pos, pos)
        self.target_vel = torch.where(over, -self.target_vel, self.target_vel)
        for l, t in enumerate(self.world.landmarks):
            t.state.pos = pos[:, l]
        robots = torch.stack([a.state.pos for a in self.world.agents], 1)
        d2 = ((robots[:, :, None] - pos[:, None]) ** 2).sum(-1)  # (B, n, m)
        self.team = (d2 <= SR * SR).any(1).float().mean(1)

    def reward(self, agent: Agent):
        return self.team

    def observation(self, agent: Agent):
        targets = torch.stack([t.state.pos for t in self.world.landmarks], 1) - agent.state.pos[:, None]
        seen = ((targets ** 2).sum(-1) <= SR * SR).float()
        return torch.cat([agent.state.pos / HALF, agent.state.vel / V_MAX,
                          (targets / SR * seen[..., None]).flatten(1), seen], -1)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--batch", type=int, default=1024)
    p.add_argument("--steps", type=int, default=100)
    args = p.parse_args(argv)
    env = make_env(Tracking(), num_envs=args.batch, device="cpu", continuous_actions=True, seed=0,
                   max_steps=None, dict_spaces=False)
    env.reset()
    actions = [torch.empty(args.batch, 2).uniform_(-V_MAX, V_MAX) for _ in range(N)]
    env.step(actions)
    start = time.perf_counter()
    for _ in range(args.steps):
        env.step(actions)
    wall = time.perf_counter() - start
    print(f"python {platform.python_version()}, vmas {vmas.__version__}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} torch threads, load average {os.getloadavg()[0]:.2f}")
    print(f"| VMAS on CPU, B = {args.batch}, eq. 1 every step: agent-steps/s | 6 | "
          f"{args.batch * N * args.steps / wall / 1e6:.3f} M |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
