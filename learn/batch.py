"""B worlds of one scenario stepped together by the ideal engine's own tick (world.engine).

:class:`BatchedWorlds` holds B worlds' TickStates as arrays batch first (B, n, ...) and steps
them with world.engine's three phases: ``sense_tick`` (the network model delivers this tick's
responses into every robot's memory, robots sense), the robots' forces (a policy's, or the
scripted strategy's own ``scripted_force``), ``move_tick`` (command loss, eqs. 10-14, targets).
Each of observe, scripted, step is one compiled call over the B worlds (prange), and the
observation rows are gathered in compiled code (swarm.features, the row a networked agent builds
too). Episode e of a batch made with seed s runs trial ``e * B + b`` of seed s in world b
(world.seeding), so one world with B = 1 gives episode k = trial k.

Robots never fail in the ideal model (a command that misses its tick gives zero force, the
network model's ``command_loss``), so every robot acts until the mission's last tick.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from metrics.coverage import covered_area, work_rows
from metrics.observation import observed_fraction
from swarm.control import control_params
from swarm.dynamics import dynamics_params
from swarm.features import feature_params, observation_size, robot_features
from swarm.memory import NEVER, memory_params
from swarm.policy import Policy, check_fits, policy_force
from world.config import ConfigError, Scenario, validate
from world.engine import (
    TickState,
    _direct,
    _neighbours,
    initial_world,
    move_tick,
    scripted_force,
    sense_tick,
    tick_state,
)
from world.network import COUNTER_NAMES, delay_table, network_params

TEAM, OWN = 0, 1
REWARDS = {"team": TEAM, "own": OWN}


def check_learning_scenario(s: Scenario, max_targets: int, max_neighbours: int, reward: str,
                            coverage_weight: float) -> Scenario:
    """The scenario validated as world.config does, and the environment's own options; ConfigError
    (one line) naming the bad value."""
    s = validate(s)
    for name, value, most in (("max_targets", max_targets, s.targets), ("max_neighbours", max_neighbours,
                                                                          s.robots - 1)):
        if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= max(most, 0):
            raise ConfigError(f"{name} must be an integer in [0, {most}], got {value!r}")
    if reward not in REWARDS:
        raise ConfigError(f"reward must be one of {', '.join(REWARDS)}, got {reward!r}")
    if not (isinstance(coverage_weight, (int, float)) and np.isfinite(coverage_weight) and coverage_weight >= 0):
        raise ConfigError(f"coverage_weight must be a finite number >= 0, got {coverage_weight!r}")
    return s


@njit(cache=True, inline="always")
def _world(bs, b):
    """World b's TickState: views into the batch's arrays."""
    return TickState(bs.robot_pos[b], bs.robot_vel[b], bs.robot_heading[b], bs.robot_turn[b], bs.target_pos[b],
                     bs.target_vel[b], bs.search_table[b], bs.known[b], bs.arrival[b], bs.bad[b], bs.sensed[b],
                     bs.force[b], bs.search_heading[b], bs.leg[b], bs.mem_sent[b], bs.answered[b], bs.hist_pos[b],
                     bs.hist_vel[b],
                     bs.hist_sensed[b], bs.est_observed[b], bs.q_sent[b], bs.q_delay[b], bs.unused_delay[b],
                     bs.est[b], bs.mask[b], bs.nbr[b], bs.tgt[b], bs.valid[b], bs.no_list[b])


@njit(cache=True, inline="always")
def _observe_robot(st, i, t, mp, npar, fp, nbr_vel, nbr_age, out):
    """Robot i's row (swarm.features) from what its memory holds at tick t's decision: the
    neighbours as swarm.memory.estimate gives them, the reports' velocities and ages."""
    if _direct(mp, npar):  # this tick's responses, at the positions they carry
        for j in range(st.robot_pos.shape[0]):
            nbr_age[j] = 0
        robot_features(st.robot_pos[i, 0], st.robot_pos[i, 1], st.robot_vel[i, 0], st.robot_vel[i, 1],
                       st.target_pos, st.sensed[i], st.robot_pos, st.robot_vel, nbr_age, st.known[i], t, fp, out)
        return
    _neighbours(st.robot_pos, i, t, st.mem_sent, st.hist_pos, st.hist_vel, mp, st.est, st.mask, st.answered)
    slots = st.hist_pos.shape[0]
    for j in range(st.robot_pos.shape[0]):
        sent = st.mem_sent[i, j]
        if sent == NEVER:
            nbr_vel[j, 0] = 0.0
            nbr_vel[j, 1] = 0.0
            nbr_age[j] = 0
        else:
            nbr_vel[j, 0] = st.hist_vel[sent % slots, j, 0]
            nbr_vel[j, 1] = st.hist_vel[sent % slots, j, 1]
            nbr_age[j] = t - sent
    robot_features(st.robot_pos[i, 0], st.robot_pos[i, 1], st.robot_vel[i, 0], st.robot_vel[i, 1],
                   st.target_pos, st.sensed[i], st.est, nbr_vel, nbr_age, st.mask, t, fp, out)


# Each phase runs one world in a plain compiled function that the batch's prange loop calls:
# numba's parallel transform, applied to the engine's inlined phases inside the prange body,
# drops their slice assignments to views of the batch (measured: search headings never written).

@njit(cache=True)
def _sense_observe_world(st, t, key, leg_steps, cp, npar, table, mp, counters, fp, obs):
    n = st.robot_pos.shape[0]
    sense_tick(st, t, key, leg_steps, cp, npar, table, mp, counters, False, np.zeros((0, 0), dtype=np.bool_))
    nbr_vel = np.zeros((n, 2))
    nbr_age = np.zeros(n, dtype=np.int64)
    for i in range(n):
        _observe_robot(st, i, t, mp, npar, fp, nbr_vel, nbr_age, obs[i])


@njit(cache=True, parallel=True)
def _sense_observe(bs, t, keys, leg_steps, cp, npar, table, mp, counters, fp, obs):
    """sense_tick of tick t in every world, then every robot's row into obs[b, i]."""
    for b in prange(bs.robot_pos.shape[0]):
        _sense_observe_world(_world(bs, b), t, keys[b], leg_steps, cp, npar, table, mp, counters[b], fp, obs[b])


@njit(cache=True)
def _scripted_world(st, t, cp, npar, mp, out):
    none = st.no_list
    for i in range(st.robot_pos.shape[0]):
        fx, fy = scripted_force(st, i, t, cp, npar, mp, False, none, none, none, none,
                                np.zeros((0, 0), dtype=np.bool_))
        out[i, 0] = fx
        out[i, 1] = fy


def _scripted(bs, t, cp, npar, mp, out):
    """The scenario's strategy's force for every robot of every world (world.engine.scripted_force)."""
    for b in prange(bs.robot_pos.shape[0]):
        _scripted_world(_world(bs, b), t, cp, npar, mp, out[b])


def _policy(obs, sizes, params, activation, force_max, out):
    """The policy's force for every row of obs (B, n, D), one row at a time (swarm.policy)."""
    width = 0
    for k in range(sizes.shape[0]):
        width = max(width, sizes[k])
    for b in prange(obs.shape[0]):
        scratch = np.zeros((2, width))
        for i in range(obs.shape[1]):
            fx, fy = policy_force(obs[b, i], sizes, params, activation, force_max, scratch)
            out[b, i, 0] = fx
            out[b, i, 1] = fy


@njit(cache=True)
def _act_world(st, t, key, npar, dp, sensing_radius, actions, reward_mode, coverage_weight, rewards) -> float:
    n = st.robot_pos.shape[0]
    size = dp.arena_size
    for i in range(n):
        st.force[i, 0] = actions[i, 0]
        st.force[i, 1] = actions[i, 1]
    move_tick(st, t, key, npar, dp)
    team = observed_fraction(st.robot_pos, st.target_pos, sensing_radius)  # eq. 1
    extra = 0.0
    if coverage_weight > 0.0:
        work = np.empty((work_rows(n), 6))
        extra = coverage_weight * covered_area(st.robot_pos, sensing_radius, size, work) / (size * size)  # eq. 2
    m = st.target_pos.shape[0]
    r2 = sensing_radius * sensing_radius
    for i in range(n):
        if reward_mode == TEAM:
            rewards[i] = team + extra
        else:
            count = 0
            for l in range(m):
                dx = st.target_pos[l, 0] - st.robot_pos[i, 0]
                dy = st.target_pos[l, 1] - st.robot_pos[i, 1]
                if dx * dx + dy * dy <= r2:  # the expression of sensed_targets
                    count += 1
            rewards[i] = count / m + extra
    return team


def _advance(bs, t, keys, leg_steps, cp, npar, table, mp, dp, fp, actions, reward_mode, coverage_weight, rewards,
             team, counters, obs):
    """Tick t's forces from ``actions`` (B, n, 2), move_tick in every world, the rewards of the new
    state (eq. 1 of the team, TEAM, or the share of the targets robot i senses, OWN; plus
    coverage_weight x eq. 2), then sense_tick of tick t + 1 and every robot's row into obs: one
    step of the environment in one compiled call."""
    for b in prange(bs.robot_pos.shape[0]):
        st = _world(bs, b)
        team[b] = _act_world(st, t, keys[b], npar, dp, cp.sensing_radius, actions[b], reward_mode, coverage_weight,
                             rewards[b])
        _sense_observe_world(st, t + 1, keys[b], leg_steps, cp, npar, table, mp, counters[b], fp, obs[b])


# Threads pay off for many worlds; for a few, starting them costs more than the step (and much
# more on a loaded machine), so small batches take the same loops without them (each a function
# of its own: numba's cache tells compiled versions apart by function, not by its options).
PARALLEL_MIN_BATCH = 16
_advance_parallel = njit(cache=True, parallel=True)(_advance)
_scripted_parallel = njit(cache=True, parallel=True)(_scripted)
_policy_parallel = njit(cache=True, parallel=True)(_policy)


@njit(cache=True)
def _advance_serial(bs, t, keys, leg_steps, cp, npar, table, mp, dp, fp, actions, reward_mode, coverage_weight,
                    rewards, team, counters, obs):
    for b in range(bs.robot_pos.shape[0]):
        st = _world(bs, b)
        team[b] = _act_world(st, t, keys[b], npar, dp, cp.sensing_radius, actions[b], reward_mode, coverage_weight,
                             rewards[b])
        _sense_observe_world(st, t + 1, keys[b], leg_steps, cp, npar, table, mp, counters[b], fp, obs[b])


@njit(cache=True)
def _scripted_serial(bs, t, cp, npar, mp, out):
    for b in range(bs.robot_pos.shape[0]):
        _scripted_world(_world(bs, b), t, cp, npar, mp, out[b])


@njit(cache=True)
def _policy_serial(obs, sizes, params, activation, force_max, out):
    scratch = np.zeros((2, sizes.max()))
    for b in range(obs.shape[0]):
        for i in range(obs.shape[1]):
            fx, fy = policy_force(obs[b, i], sizes, params, activation, force_max, scratch)
            out[b, i, 0] = fx
            out[b, i, 1] = fy


class BatchedWorlds:
    """B worlds of a scenario, batch first; reset, observe, act as compiled calls.

    ``max_targets`` (K_t) and ``max_neighbours`` (K_r): the observation's slots (swarm.features);
    ``reward``: "team" (eq. 1, shared, the default) or "own" (the share of targets this robot
    senses); ``coverage_weight``: adds that multiple of eq. 2 (the covered share of the arena).
    """

    def __init__(self, scenario: Scenario, batch: int = 1, *, max_targets: int | None = None,
                 max_neighbours: int | None = None, reward: str = "team", coverage_weight: float = 0.0) -> None:
        if not isinstance(batch, int) or isinstance(batch, bool) or batch < 1:
            raise ConfigError(f"batch must be an integer >= 1, got {batch!r}")
        kt = min(scenario.targets, 4) if max_targets is None else max_targets
        kr = min(scenario.robots - 1, 4) if max_neighbours is None else max_neighbours
        self.scenario = check_learning_scenario(scenario, kt, kr, reward, coverage_weight)
        s = self.scenario
        self.batch = batch
        self.robots, self.targets, self.steps = s.robots, s.targets, s.steps
        self.cp, self.dp = control_params(s), dynamics_params(s)
        self.npar, self.mp = network_params(s), memory_params(s)
        self.table = delay_table(s)
        self.fp = feature_params(s, kt, kr)
        self.max_targets, self.max_neighbours = kt, kr
        self.observation_size = observation_size(kt, kr)
        self.force_max = s.robot_max_speed / s.dt  # eq. 11's F_max
        self.reward_mode = REWARDS[reward]
        self.coverage_weight = float(coverage_weight)
        self.obs = np.zeros((batch, s.robots, self.observation_size))
        self.rewards = np.zeros((batch, s.robots))
        self.team = np.zeros(batch)  # eq. 1 of each world's state after the last step
        self.forces = np.zeros((batch, s.robots, 2))
        self.counters = np.zeros((batch, len(COUNTER_NAMES)), dtype=np.int64)
        self._spare_counters = np.zeros_like(self.counters)
        self.tick = 0
        self.episode = 0
        self.seed = s.seed
        self.state: TickState | None = None
        self.keys = np.zeros(batch, dtype=np.uint64)

    def reset(self, seed: int | None = None, trials=None) -> np.ndarray:
        """Start the next episode (episode 0 of ``seed`` if given); returns obs (B, n, D) of tick 0.

        ``trials``: B trial numbers to run instead of ``episode * B + b`` (a learner evaluating
        several candidates on the same trials)."""
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= 2**63 - 1:
                raise ConfigError(f"seed must be an integer in [0, 2^63-1], got {seed!r}")
            self.seed, self.episode = int(seed), 0
        elif self.state is not None:
            self.episode += 1
        s = self.scenario if self.seed == self.scenario.seed else self.scenario.replace(seed=self.seed)
        states = []
        for b in range(self.batch):
            w = initial_world(s, self.episode * self.batch + b if trials is None else int(trials[b]))
            states.append(tick_state(w.robot_pos, w.robot_vel, w.robot_heading, w.robot_turn_rate, w.target_pos,
                                     w.target_vel, w.search_table, self.cp, self.npar, self.mp, False))
            self.keys[b] = np.uint64(w.network_key)
        self.state = TickState(*[np.stack(field) for field in zip(*states, strict=True)])
        self.counters[:] = 0
        self.tick = 0
        self._sense(self.counters)
        return self.obs

    def _sense(self, counters: np.ndarray) -> None:
        _sense_observe(self.state, self.tick, self.keys, self.scenario.search_leg_steps, self.cp, self.npar,
                       self.table, self.mp, counters, self.fp, self.obs)

    def scripted_forces(self) -> np.ndarray:
        """(B, n, 2): the scenario's strategy's forces at this tick (what run_ideal would apply)."""
        scripted = _scripted_parallel if self.batch >= PARALLEL_MIN_BATCH else _scripted_serial
        scripted(self.state, self.tick, self.cp, self.npar, self.mp, self.forces)
        return self.forces

    def policy_forces(self, policy: Policy) -> np.ndarray:
        """(B, n, 2): the policy's forces from this tick's observation rows."""
        check_fits(policy, self.observation_size, "policy")
        forward = _policy_parallel if self.batch >= PARALLEL_MIN_BATCH else _policy_serial
        forward(self.obs, policy.sizes, policy.params, policy.activation, self.force_max, self.forces)
        return self.forces

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """Apply forces (B, n, 2) for this tick; returns (obs of the next tick, rewards (B, n),
        truncated). After the last tick the observation is sensed on a tick past the mission
        (its messages are not counted)."""
        if self.state is None:
            raise RuntimeError("call reset() before step()")
        if self.tick >= self.steps:
            raise RuntimeError("the episode is over (truncated): call reset()")
        actions = np.ascontiguousarray(actions, dtype=np.float64)
        if actions.shape != (self.batch, self.robots, 2):
            raise ValueError(f"actions must have shape {(self.batch, self.robots, 2)}, got {actions.shape}")
        done = self.tick + 1 >= self.steps
        advance = _advance_parallel if self.batch >= PARALLEL_MIN_BATCH else _advance_serial
        advance(self.state, self.tick, self.keys, self.scenario.search_leg_steps, self.cp, self.npar, self.table,
                self.mp, self.dp, self.fp, actions, self.reward_mode, self.coverage_weight, self.rewards, self.team,
                self._spare_counters if done else self.counters, self.obs)
        self.tick += 1
        return self.obs, self.rewards, done
