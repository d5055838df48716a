"""B worlds of one scenario stepped together by the ideal engine's own tick (world.engine).

:class:`BatchedWorlds` holds B worlds' TickStates as arrays batch first (B, n, ...) and steps
them with world.engine's three phases: ``sense_tick`` (the network model delivers this tick's
responses into every robot's memory, robots sense), the robots' forces (a policy's, or the
scripted strategy's own ``scripted_force``), ``move_tick`` (command loss, eqs. 10-14, targets).
Each of observe, scripted, step is one compiled call, one loop over the B worlds with no
allocation per world, and the observation rows are gathered in compiled code (swarm.features,
the row a networked agent builds too). Episode e of a batch made with seed s runs trial
``e * B + b`` of seed s in world b (world.seeding), so one world with B = 1 gives episode k =
trial k.

Robots never fail in the ideal model (a command that misses its tick gives zero force, the
network model's ``command_loss``), so every robot acts until the mission's last tick.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from metrics.coverage import covered_area, work_rows
from metrics.observation import observed_fraction
from swarm.control import ControlParams, control_params
from swarm.dynamics import DynamicsParams, dynamics_params
from swarm.features import FeatureParams, feature_params, observation_size, robot_features_into
from swarm.memory import NEVER, MemoryParams, memory_params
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
from world.network import COUNTER_NAMES, NetworkParams, delay_table, network_params

TEAM, OWN = 0, 1
REWARDS = {"team": TEAM, "own": OWN}

# numba's OpenMP threads spin while they wait for work; where other processes hold a core, the
# spinning thread takes the core its partner needs (the threaded step at half the speed of one
# loop: BENCHMARKS.md, "Learning environment"). OpenMP reads this when it starts (numba's first
# parallel call, not its import); a value the user set wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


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


# The B worlds' TickStates live in three flat buffers, one per dtype (float64, bool, int64):
# each field of the batch, (B, ...) C-contiguous, at an offset (LAYOUT rows: offset, then the
# per-world shape). A compiled call then takes three arrays instead of 29 and plain tuples
# instead of the parameters' NamedTuples: numba types a NamedTuple argument in Python, field by
# field, which cost more than the whole step of one world (~50 us a call, measured). The call
# rebuilds the batch's fields once (a reshape each) and world b's TickState by indexing them.
KINDS = (np.float64, np.bool_, np.int64)
_NDIM = (2, 2, 1, 1, 2, 2, 2, 2, 2, 2, 2, 2, 1, 1, 2, 2, 3, 3, 3, 2, 3, 3, 2, 2, 1, 2, 2, 1, 1)


@njit(cache=True, inline="always")
def _b1(buf, lay, batch):
    return buf[lay[0]:lay[0] + batch * lay[1]].reshape((batch, lay[1]))


@njit(cache=True, inline="always")
def _b2(buf, lay, batch):
    return buf[lay[0]:lay[0] + batch * lay[1] * lay[2]].reshape((batch, lay[1], lay[2]))


@njit(cache=True, inline="always")
def _b3(buf, lay, batch):
    return buf[lay[0]:lay[0] + batch * lay[1] * lay[2] * lay[3]].reshape((batch, lay[1], lay[2], lay[3]))


@njit(cache=True, inline="always")
def _batch_state(bufs, lay, batch):
    """The batch's TickState, (B, ...) views into the buffers (fields in TickState's order, _NDIM)."""
    fb, bb, ib = bufs
    return TickState(_b2(fb, lay[0], batch), _b2(fb, lay[1], batch), _b1(fb, lay[2], batch),
                     _b1(fb, lay[3], batch), _b2(fb, lay[4], batch), _b2(fb, lay[5], batch),
                     _b2(fb, lay[6], batch), _b2(bb, lay[7], batch), _b2(fb, lay[8], batch),
                     _b2(bb, lay[9], batch), _b2(bb, lay[10], batch), _b2(fb, lay[11], batch),
                     _b1(fb, lay[12], batch), _b1(ib, lay[13], batch), _b2(ib, lay[14], batch),
                     _b2(bb, lay[15], batch), _b3(fb, lay[16], batch), _b3(fb, lay[17], batch),
                     _b3(bb, lay[18], batch), _b2(bb, lay[19], batch), _b3(ib, lay[20], batch),
                     _b3(fb, lay[21], batch), _b2(fb, lay[22], batch), _b2(fb, lay[23], batch),
                     _b1(bb, lay[24], batch), _b2(fb, lay[25], batch), _b2(fb, lay[26], batch),
                     _b1(bb, lay[27], batch), _b1(ib, lay[28], batch))


@njit(cache=True, inline="always")
def _world(bs, b):
    """World b's TickState: views into the batch's arrays."""
    return TickState(bs.robot_pos[b], bs.robot_vel[b], bs.robot_heading[b], bs.robot_turn[b], bs.target_pos[b],
                     bs.target_vel[b], bs.search_table[b], bs.known[b], bs.arrival[b], bs.bad[b], bs.sensed[b],
                     bs.force[b], bs.search_heading[b], bs.leg[b], bs.mem_sent[b], bs.answered[b], bs.hist_pos[b],
                     bs.hist_vel[b], bs.hist_sensed[b], bs.est_observed[b], bs.q_sent[b], bs.q_delay[b],
                     bs.unused_delay[b], bs.est[b], bs.mask[b], bs.nbr[b], bs.tgt[b], bs.valid[b], bs.no_list[b])


def pack_states(states: list[TickState]) -> tuple[tuple[np.ndarray, ...], np.ndarray, TickState]:
    """B worlds' TickStates (same shapes) into the three buffers: (buffers, layout, the batch's
    TickState of (B, ...) views into them, for reading from Python)."""
    batch, sample = len(states), states[0]
    layout = np.zeros((len(TickState._fields), 4), dtype=np.int64)
    used = [0, 0, 0]
    for k, field in enumerate(sample):
        kind = KINDS.index(field.dtype.type)
        assert field.ndim == _NDIM[k], TickState._fields[k]
        layout[k, 0] = used[kind]
        layout[k, 1:1 + field.ndim] = field.shape
        used[kind] += batch * field.size
    buffers = tuple(np.zeros(size, dtype=dtype) for size, dtype in zip(used, KINDS, strict=True))
    views = []
    for k, field in enumerate(sample):
        lo = int(layout[k, 0])
        view = buffers[KINDS.index(field.dtype.type)][lo:lo + batch * field.size].reshape((batch, *field.shape))
        for b, st in enumerate(states):
            view[b] = st[k]
        views.append(view)
    return buffers, layout, TickState(*views)


@njit(cache=True, inline="always")
def _observe_world(st, t, mp, npar, fp, nbr_vel, nbr_age, rows, d2s, obs):
    """Every robot's row (swarm.features) from what its memory holds at tick t's decision: the
    neighbours as swarm.memory.estimate gives them, the reports' velocities and ages."""
    n = st.robot_pos.shape[0]
    pos, vel, targets, sensed = st.robot_pos, st.robot_vel, st.target_pos, st.sensed
    if _direct(mp, npar):  # this tick's responses, at the positions they carry
        known = st.known
        for j in range(n):
            nbr_age[j] = 0
        for i in range(n):
            robot_features_into(pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1], targets, sensed[i], pos, vel, nbr_age,
                                known[i], t, fp, rows, d2s, obs[i])
        return
    mem_sent, hist_vel, est, mask = st.mem_sent, st.hist_vel, st.est, st.mask
    slots = st.hist_pos.shape[0]
    for i in range(n):
        _neighbours(pos, i, t, mem_sent, st.hist_pos, hist_vel, mp, est, mask, st.answered)
        for j in range(n):
            sent = mem_sent[i, j]
            if sent == NEVER:
                nbr_vel[j, 0] = 0.0
                nbr_vel[j, 1] = 0.0
                nbr_age[j] = 0
            else:
                nbr_vel[j, 0] = hist_vel[sent % slots, j, 0]
                nbr_vel[j, 1] = hist_vel[sent % slots, j, 1]
                nbr_age[j] = t - sent
        robot_features_into(pos[i, 0], pos[i, 1], vel[i, 0], vel[i, 1], targets, sensed[i], est, nbr_vel, nbr_age,
                            mask, t, fp, rows, d2s, obs[i])


class _Scratch(NamedTuple):
    nbr_vel: np.ndarray
    nbr_age: np.ndarray
    rows: np.ndarray
    d2s: np.ndarray
    observed: np.ndarray
    work: np.ndarray


def scratch_arrays(batch: int, n: int, fp: FeatureParams) -> tuple[np.ndarray, ...]:
    """Every world's scratch (_Scratch's fields, batch first), made once: a step allocates nothing."""
    slots = max(fp.max_targets, fp.max_neighbours, 1)
    return (np.zeros((batch, n, 2)), np.zeros((batch, n), dtype=np.int64), np.zeros((batch, slots), dtype=np.int64),
            np.zeros((batch, slots)), np.zeros((batch, 0, 0), dtype=np.bool_), np.zeros((batch, work_rows(n), 6)))


@njit(cache=True, inline="always")
def _scratch(scr, b):
    """World b's scratch rows."""
    return _Scratch(scr[0][b], scr[1][b], scr[2][b], scr[3][b], scr[4][b], scr[5][b])


@njit(cache=True, inline="always")
def _sense_observe_world(st, t, key, leg_steps, cp, npar, table, mp, counters, fp, sc, obs):
    """sense_tick of tick t, then every robot's row into obs[i]."""
    sense_tick(st, t, key, leg_steps, cp, npar, table, mp, counters, False, sc.observed)
    _observe_world(st, t, mp, npar, fp, sc.nbr_vel, sc.nbr_age, sc.rows, sc.d2s, obs)


@njit(cache=True, inline="always")
def _act_world(st, t, key, npar, dp, sensing_radius, actions, reward_mode, coverage_weight, work, rewards) -> float:
    # The fields into locals once, not read from st inside the loops (in the observation's
    # gather, reading them per robot cost 3x).
    force, pos, targets = st.force, st.robot_pos, st.target_pos
    n = pos.shape[0]
    size = dp.arena_size
    for i in range(n):
        force[i, 0] = actions[i, 0]
        force[i, 1] = actions[i, 1]
    move_tick(st, t, key, npar, dp)
    team = observed_fraction(pos, targets, sensing_radius)  # eq. 1
    extra = 0.0
    if coverage_weight > 0.0:
        extra = coverage_weight * covered_area(pos, sensing_radius, size, work) / (size * size)  # eq. 2
    if reward_mode == TEAM:
        for i in range(n):
            rewards[i] = team + extra
        return team
    m = targets.shape[0]
    r2 = sensing_radius * sensing_radius
    for i in range(n):
        count = 0
        for l in range(m):
            dx = targets[l, 0] - pos[i, 0]
            dy = targets[l, 1] - pos[i, 1]
            if dx * dx + dy * dy <= r2:  # the expression of sensed_targets
                count += 1
        rewards[i] = count / m + extra
    return team


@njit(cache=True)
def _sense_observe(bufs, lay, t, keys, leg_steps, cpt, npt, table, mpt, counters, fpt, scr, obs):
    """sense_tick of tick t in every world, then every robot's row into obs[b, i]."""
    cp, npar, mp, fp = ControlParams(*cpt), NetworkParams(*npt), MemoryParams(*mpt), FeatureParams(*fpt)
    bs = _batch_state(bufs, lay, obs.shape[0])
    for b in range(obs.shape[0]):
        _sense_observe_world(_world(bs, b), t, keys[b], leg_steps, cp, npar, table, mp, counters[b],
                             fp, _scratch(scr, b), obs[b])


@njit(cache=True)
def _scripted(bufs, lay, t, cpt, npt, mpt, out):
    """The scenario's strategy's force for every robot of every world (world.engine.scripted_force)."""
    cp, npar, mp = ControlParams(*cpt), NetworkParams(*npt), MemoryParams(*mpt)
    bs = _batch_state(bufs, lay, out.shape[0])
    observed = np.zeros((0, 0), dtype=np.bool_)
    for b in range(out.shape[0]):
        st = _world(bs, b)
        none = st.no_list
        for i in range(out.shape[1]):
            fx, fy = scripted_force(st, i, t, cp, npar, mp, False, none, none, none, none, observed)
            out[b, i, 0] = fx
            out[b, i, 1] = fy


@njit(cache=True, parallel=True)
def policy_rows(obs, sizes, params, candidate, activation, force_max, out):
    """The force of every row of obs (B, n, D) into out (B, n, 2), world b's rows through the
    parameters params[candidate[b]] (params: float[C, count]; one policy: C = 1, candidate 0),
    one row at a time (swarm.policy.policy_force, what an agent computes), worlds on numba's
    threads (each row's numbers are the same whichever thread computes it)."""
    width = 0
    for k in range(sizes.shape[0]):
        width = max(width, sizes[k])
    for b in prange(obs.shape[0]):
        scratch = np.zeros((2, width))
        for i in range(obs.shape[1]):
            fx, fy = policy_force(obs[b, i], sizes, params[candidate[b]], activation, force_max, scratch)
            out[b, i, 0] = fx
            out[b, i, 1] = fy


@njit(cache=True)
def _step_world(bs, b, t, keys, leg_steps, cp, npar, table, mp, dp, fp, actions, reward_mode, coverage_weight,
                rewards, team, counters, scr, obs):
    """World b's step: tick t's forces from ``actions[b]``, move_tick, the rewards of the new state
    (eq. 1 of the team, TEAM, or the share of the targets robot i senses, OWN; plus
    coverage_weight x eq. 2), then sense_tick of tick t + 1 and every robot's row into obs[b]."""
    st = _world(bs, b)
    team[b] = _act_world(st, t, keys[b], npar, dp, cp.sensing_radius, actions[b], reward_mode, coverage_weight,
                         scr[5][b], rewards[b])
    _sense_observe_world(st, t + 1, keys[b], leg_steps, cp, npar, table, mp, counters[b], fp, _scratch(scr, b),
                         obs[b])


# One step of the environment is one compiled call: every world's _step_world, one after the
# other or on numba's threads (by default from PARALLEL_MIN_BATCH worlds on: for a few, starting
# the threads costs more than the step); each world's numbers are the same either way. Two
# functions, not one compiled twice: numba's cache tells compiled versions apart by function,
# not by its options.
PARALLEL_MIN_BATCH = 64


@njit(cache=True)
def _advance_serial(bufs, lay, t, keys, leg_steps, cpt, npt, table, mpt, dpt, fpt, actions, reward_mode,
                    coverage_weight, rewards, team, counters, scr, obs):
    cp, npar, mp = ControlParams(*cpt), NetworkParams(*npt), MemoryParams(*mpt)
    dp, fp = DynamicsParams(*dpt), FeatureParams(*fpt)
    bs = _batch_state(bufs, lay, obs.shape[0])
    for b in range(obs.shape[0]):
        _step_world(bs, b, t, keys, leg_steps, cp, npar, table, mp, dp, fp, actions, reward_mode, coverage_weight,
                    rewards, team, counters, scr, obs)


@njit(cache=True, parallel=True)
def _advance_parallel(bufs, lay, t, keys, leg_steps, cpt, npt, table, mpt, dpt, fpt, actions, reward_mode,
                      coverage_weight, rewards, team, counters, scr, obs):
    cp, npar, mp = ControlParams(*cpt), NetworkParams(*npt), MemoryParams(*mpt)
    dp, fp = DynamicsParams(*dpt), FeatureParams(*fpt)
    bs = _batch_state(bufs, lay, obs.shape[0])
    for b in prange(obs.shape[0]):
        _step_world(bs, b, t, keys, leg_steps, cp, npar, table, mp, dp, fp, actions, reward_mode, coverage_weight,
                    rewards, team, counters, scr, obs)


class BatchedWorlds:
    """B worlds of a scenario, batch first; reset, observe, act as compiled calls.

    ``max_targets`` (K_t) and ``max_neighbours`` (K_r): the observation's slots (swarm.features);
    ``reward``: "team" (eq. 1, shared, the default) or "own" (the share of targets this robot
    senses); ``coverage_weight``: adds that multiple of eq. 2 (the covered share of the arena);
    ``threads``: step the worlds on numba's threads (the same numbers); None (the default): from
    PARALLEL_MIN_BATCH worlds on.
    """

    def __init__(self, scenario: Scenario, batch: int = 1, *, max_targets: int | None = None,
                 max_neighbours: int | None = None, reward: str = "team", coverage_weight: float = 0.0,
                 threads: bool | None = None) -> None:
        if not isinstance(batch, int) or isinstance(batch, bool) or batch < 1:
            raise ConfigError(f"batch must be an integer >= 1, got {batch!r}")
        if threads is not None and not isinstance(threads, bool):
            raise ConfigError(f"threads must be True, False or None (from {PARALLEL_MIN_BATCH} worlds on), "
                              f"got {threads!r}")
        self.threads = batch >= PARALLEL_MIN_BATCH if threads is None else threads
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
        self._candidate = np.zeros(batch, dtype=np.int64)  # policy_rows' for one policy
        self._scratch = scratch_arrays(batch, s.robots, self.fp)
        self.counters = np.zeros((batch, len(COUNTER_NAMES)), dtype=np.int64)
        self._spare_counters = np.zeros_like(self.counters)
        self.tick = 0
        self.episode = 0
        self.seed = s.seed
        self.state: TickState | None = None
        self.keys = np.zeros(batch, dtype=np.uint64)
        self.leg_steps = s.search_leg_steps
        # the parameters as plain tuples (the kernels rebuild the NamedTuples: see KINDS)
        self._cpt, self._npt, self._mpt = tuple(self.cp), tuple(self.npar), tuple(self.mp)
        self._dpt, self._fpt = tuple(self.dp), tuple(self.fp)
        self._buffers: tuple[np.ndarray, ...] = ()
        self._layout = np.zeros((0, 4), dtype=np.int64)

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
        self._buffers, self._layout, self.state = pack_states(states)
        self.counters[:] = 0
        self.tick = 0
        self._sense(self.counters)
        return self.obs

    def _sense(self, counters: np.ndarray) -> None:
        _sense_observe(self._buffers, self._layout, self.tick, self.keys, self.leg_steps, self._cpt, self._npt,
                       self.table, self._mpt, counters, self._fpt, self._scratch, self.obs)

    def scripted_forces(self) -> np.ndarray:
        """(B, n, 2): the scenario's strategy's forces at this tick (what run_ideal would apply)."""
        _scripted(self._buffers, self._layout, self.tick, self._cpt, self._npt, self._mpt, self.forces)
        return self.forces

    def policy_forces(self, policy: Policy) -> np.ndarray:
        """(B, n, 2): the policy's forces from this tick's observation rows."""
        check_fits(policy, self.observation_size, "policy")
        policy_rows(self.obs, policy.sizes, policy.params[None], self._candidate, policy.activation, self.force_max,
                    self.forces)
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
        args = (self._buffers, self._layout, self.tick, self.keys, self.leg_steps, self._cpt, self._npt, self.table,
                self._mpt, self._dpt, self._fpt, actions, self.reward_mode, self.coverage_weight, self.rewards,
                self.team, self._spare_counters if done else self.counters, self._scratch, self.obs)
        if self.threads:
            _advance_parallel(*args)
        else:
            _advance_serial(*args)
        self.tick += 1
        return self.obs, self.rewards, done
