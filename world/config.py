"""Typed scenario configuration, validated once at the edge.

Everything the core needs to run a mission is in a :class:`Scenario`. It is built from
command-line flags or a TOML/JSON mapping (:func:`scenario_from_dict`), checked by
:func:`validate`, and from then on trusted: the engines never parse strings. Where the
paper is silent or ambiguous the default is documented in ``docs/decisions.md``.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec

# acmommt, and Parker's baselines local (its force vectors without weights) and random
STRATEGIES = ("ldrt", "apf", "sn", "acmommt", "local", "random")
ACMOMMT_WEIGHTS = ("share", "any")  # readings of A-CMOMMT's weights (docs/decisions.md)
ATTRACTIONS = ("spring", "literal", "sign_flipped")
DYNAMICS = ("point_mass", "unicycle")
DENSITY_AREAS = ("own", "common")
TARGET_SPEEDS = ("fixed", "uniform")
SEARCH_WALLS = ("stay", "reflect")
RADIOS = ("disc", "soft")
DELAY_MODELS = ("uniform", "exponential")  # the shape of a message's delay beyond `latency`
MAX_MEMORY = 1000  # ticks a robot may remember a neighbour
MAX_DELAY_TABLE = 1001  # entries of an empirical delay distribution
MAX_SEED = 2**63 - 1
MAX_ENTITIES = 100_000
# Positions of a 1e9 m arena still resolve 1e-7 m in float64 and its area is finite; beyond,
# motion of a few m/s is lost in rounding and the coverage ratio turns into inf/inf.
MAX_ARENA = 1e9
# A swarm density is given in robots per 100 x 100 m, the paper's arena: its largest swarm
# (Fig. 5, n = m = 12) is 12. `density` is an input only: it fixes arena_size for the robot
# count (arena_for_density), and the Scenario keeps the arena, so the engines and the wire
# schema know nothing of it.
DENSITY_AREA_SIDE = 100.0
PAPER_DENSITY = 12.0


class ConfigError(ValueError):
    """A configuration value is out of range; the message is one line for the user."""


class GilbertElliott(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Two-state bursty loss per directed link (good/bad), one transition per tick."""

    p_good_to_bad: float = 0.05
    p_bad_to_good: float = 0.25
    loss_good: float = 0.0
    loss_bad: float = 1.0


class NetworkModel(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What the network does to request/response messages (both engines apply it)."""

    loss: float = 0.0  # independent loss probability per delivered message
    burst: GilbertElliott | None = None  # bursty loss; when set it replaces `loss`
    latency: float = 0.0  # simulated seconds per message: the least delay
    jitter: float = 0.0  # extra delay per message, its shape set by delay_model
    # "uniform": latency + jitter * U[0, 1) (at most latency + jitter); "exponential": latency +
    # jitter * Exp(1), a shifted exponential with minimum latency and mean latency + jitter.
    delay_model: str = "uniform"  # one of DELAY_MODELS
    decision_time: float = 0.5  # seconds after tick start when robots compute their force
    # Radio: "disc" delivers within comm_radius and never beyond; "soft" receives each message
    # with probability 1 / (1 + exp((d - comm_radius) / radio_width)) at distance d.
    radio: str = "disc"  # one of RADIOS
    radio_width: float = 3.0  # m, the soft radio's logistic width (10-90 % over 4.39 widths)
    # Empirical delay distribution: quantiles at equally spaced probabilities 0..1 (seconds),
    # added to latency + jitter * u; empty: none. Measured real delays are fed back this way.
    delay_table: tuple[float, ...] = ()
    # 0: each message draws its own delay_table quantile; g >= 1: one draw per (group, tick),
    # shared by every message the group's robots send, the robots split into g agent processes
    # as launch.py splits them (world.network.delay_group_size): correlated delays.
    delay_groups: int = 0
    command_loss: float = 0.0  # probability that a robot's command misses its tick (zero force)

    @property
    def is_perfect(self) -> bool:
        """True when no message can be lost or late: the paper's ideal network."""
        longest = max(self.delay_table) if self.delay_table else 0.0
        # An exponential tail is unbounded: some message is late whenever jitter > 0.
        extra = math.inf if self.delay_model == "exponential" and self.jitter > 0.0 else self.jitter
        return (
            self.burst is None
            and self.loss == 0.0
            and self.radio == "disc"
            and 2.0 * (self.latency + extra + longest) <= self.decision_time
        )


class Scenario(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One mission configuration (the paper's defaults unless stated)."""

    robots: int = 6
    targets: int = 6
    strategy: str = "ldrt"  # one of STRATEGIES
    sensing_radius: float = 15.0  # sr; not stated for Figs. 5-8, chosen from the paper's SN numbers
    comm_radius: float = 30.0  # cr; middle of Fig. 9's range, cr = 2 sr as in all its groups
    arena_size: float = 100.0  # square arena [0, size]^2
    robot_max_speed: float = 3.0
    target_max_speed: float = 2.0
    target_speed: str = "fixed"  # one of TARGET_SPEEDS
    dt: float = 1.0
    duration: float = 1000.0
    # Gains (eqs. 8-9), not given by the paper: a choice, not derived and not fitted
    # (docs/decisions.md #15). REPRODUCTION.md maps both strategies over alpha x beta beside it.
    alpha: float = 0.2
    beta: float = 0.1
    attraction: str = "spring"  # one of ATTRACTIONS (reading of eq. 9)
    dynamics: str = "point_mass"  # one of DYNAMICS
    density_area: str = "own"  # one of DENSITY_AREAS: eqs. 3-4 over pi cr^2 / pi sr^2, or one common area
    max_turn_rate: float = math.pi  # rad/s, unicycle only
    search_leg: float = 10.0  # seconds a random-search heading is kept
    # One of SEARCH_WALLS: a search heading pointing out of the arena from the boundary is kept
    # until the next leg ("stay") or mirrored back in like a target's velocity ("reflect").
    search_wall: str = "reflect"
    # A-CMOMMT (Parker 2002), in her names; None: scaled to sr (acmommt_ranges, decisions.md).
    do1: float | None = None  # robot-target force repulsive below, 0 at do1
    do2: float | None = None  # full attraction from do2 ...
    do3: float | None = None  # ... to do3
    predictive_tracking_range: float | None = None  # attraction falls to 0 here
    dr1: float | None = None  # robot-robot repulsion full below dr1 ...
    dr2: float | None = None  # ... falling to 0 at dr2
    acmommt_weights: str = "share"  # one of ACMOMMT_WEIGHTS
    acmommt_observed_weight: float = 0.5  # "any": weight of a target a neighbour observes
    # A-CMOMMT: a target a known neighbour reports observing that this robot does not sense
    # attracts it, placed at its reporters' mean position (docs/decisions.md A5).
    predictive_tracking: bool = False
    seed: int = 0
    trials: int = 1
    network: NetworkModel = NetworkModel()
    # What a robot keeps of its neighbours (swarm/memory.py): the last position (and velocity)
    # heard from each, used while at most `memory` ticks old (0: only this tick's responses,
    # the paper's exchange); `extrapolate` advances a remembered position by velocity x age.
    memory: int = 0
    extrapolate: bool = False
    # Disc radio: drop a remembered neighbour believed within cr that did not answer at this
    # decision point (no ghosts of neighbours that left; docs/decisions.md #26). No effect at memory 0.
    forget_unanswered: bool = False

    @property
    def robot_density(self) -> float:
        """Robots per 100 x 100 m (the unit of ``density``; 6 in the paper's default arena)."""
        return self.robots * (DENSITY_AREA_SIDE / self.arena_size) ** 2

    @property
    def steps(self) -> int:
        """Number of control ticks in the mission."""
        return int(round(self.duration / self.dt))

    @property
    def search_leg_steps(self) -> int:
        """Ticks per random-search heading."""
        return max(1, int(round(self.search_leg / self.dt)))

    @property
    def search_legs(self) -> int:
        """Length of each robot's search-heading table."""
        return self.steps // self.search_leg_steps + 1

    def acmommt_ranges(self) -> tuple[float, float, float, float, float, float]:
        """(do1, do2, do3, predictive_tracking_range, dr1, dr2) in metres, each one given or its
        default scaled to the sensing radius (docs/decisions.md, A-CMOMMT)."""
        sr = self.sensing_radius
        # with predictive tracking its range reaches beyond sr (to cr's default), else sr
        defaults = (0.2 * sr, 0.4 * sr, sr, 2.0 * sr if self.predictive_tracking else sr, sr, 2.0 * sr)
        given = (self.do1, self.do2, self.do3, self.predictive_tracking_range, self.dr1, self.dr2)
        return tuple(float(d if g is None else g) for g, d in zip(given, defaults, strict=True))

    def replace(self, **changes: Any) -> Scenario:
        """A validated copy with some fields changed."""
        return validate(msgspec.structs.replace(self, **changes))


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(message)


def _finite(name: str, value: float) -> None:
    _check(isinstance(value, (int, float)) and math.isfinite(value), f"{name} must be a finite number, got {value!r}")


def _probability(name: str, value: float) -> None:
    _finite(name, value)
    _check(0.0 <= value <= 1.0, f"{name} must be a probability in [0, 1], got {value}")


ACMOMMT_RANGE_NAMES = ("do1", "do2", "do3", "predictive_tracking_range", "dr1", "dr2")


def _check_acmommt_ranges(s: Scenario) -> None:
    for name in ACMOMMT_RANGE_NAMES:
        value = getattr(s, name)
        if value is not None:
            _finite(name, value)
            _check(value >= 0, f"{name} must be >= 0, got {value}")
    values = dict(zip(ACMOMMT_RANGE_NAMES, s.acmommt_ranges(), strict=True))
    # Parker's bands in order: do1 < do2 <= do3 <= predictive_tracking_range, dr1 < dr2.
    for low, high, strict in (("do1", "do2", True), ("do2", "do3", False),
                              ("do3", "predictive_tracking_range", False), ("dr1", "dr2", True)):
        a, b = values[low], values[high]
        if not (a < b if strict else a <= b):
            name = high if getattr(s, high) is not None else low  # blame one the user set
            _check(False, f"{name} must keep {low} {'<' if strict else '<='} {high}, got {low} = "
                          f"{a:g} and {high} = {b:g} (unset ones follow sensing_radius)")


def validate(s: Scenario) -> Scenario:
    """Check every value; raise ConfigError naming the field and what is allowed."""
    _check(1 <= s.robots <= MAX_ENTITIES, f"robots must be an integer in [1, {MAX_ENTITIES}], got {s.robots}")
    _check(1 <= s.targets <= MAX_ENTITIES, f"targets must be an integer in [1, {MAX_ENTITIES}], got {s.targets}")
    _check(s.strategy in STRATEGIES, f"strategy must be one of {', '.join(STRATEGIES)}, got {s.strategy!r}")
    _check(s.attraction in ATTRACTIONS, f"attraction must be one of {', '.join(ATTRACTIONS)}, got {s.attraction!r}")
    _check(s.dynamics in DYNAMICS, f"dynamics must be one of {', '.join(DYNAMICS)}, got {s.dynamics!r}")
    _check(s.density_area in DENSITY_AREAS,
           f"density_area must be one of {', '.join(DENSITY_AREAS)}, got {s.density_area!r}")
    _check(s.acmommt_weights in ACMOMMT_WEIGHTS,
           f"acmommt_weights must be one of {', '.join(ACMOMMT_WEIGHTS)}, got {s.acmommt_weights!r}")
    _check(s.target_speed in TARGET_SPEEDS,
           f"target_speed must be one of {', '.join(TARGET_SPEEDS)}, got {s.target_speed!r}")
    _check(s.search_wall in SEARCH_WALLS,
           f"search_wall must be one of {', '.join(SEARCH_WALLS)}, got {s.search_wall!r}")
    for name in ("arena_size", "sensing_radius", "comm_radius", "robot_max_speed", "dt", "duration",
                 "max_turn_rate", "search_leg"):
        value = getattr(s, name)
        _finite(name, value)
        _check(value > 0, f"{name} must be > 0, got {value}")
    _check(s.arena_size <= MAX_ARENA, f"arena_size must be at most {MAX_ARENA:g} m, got {s.arena_size}")
    diagonal = s.arena_size * math.sqrt(2.0)
    for name in ("sensing_radius", "comm_radius"):
        value = getattr(s, name)
        _check(value <= diagonal, f"{name} must be at most the arena diagonal {diagonal:.4g} m, got {value}")
    _finite("target_max_speed", s.target_max_speed)
    _check(s.target_max_speed >= 0, f"target_max_speed must be >= 0, got {s.target_max_speed}")
    _check(s.target_max_speed * s.dt <= s.arena_size,
           f"target_max_speed * dt must be at most arena_size ({s.arena_size}), got {s.target_max_speed * s.dt}")
    for name in ("alpha", "beta"):
        value = getattr(s, name)
        _finite(name, value)
        _check(value >= 0, f"{name} must be >= 0, got {value}")
    _probability("acmommt_observed_weight", s.acmommt_observed_weight)
    _check_acmommt_ranges(s)
    _check(1 <= s.steps <= 10_000_000, f"duration / dt must give between 1 and 10^7 steps, got {s.steps}")
    _check(abs(s.steps * s.dt - s.duration) <= 1e-9 * s.duration,
           f"duration ({s.duration}) must be a whole multiple of dt ({s.dt})")
    _check(0 <= s.seed <= MAX_SEED, f"seed must be an integer in [0, 2^63-1], got {s.seed}")
    _check(1 <= s.trials <= 1_000_000, f"trials must be an integer in [1, 10^6], got {s.trials}")
    _check(isinstance(s.memory, int) and not isinstance(s.memory, bool) and 0 <= s.memory <= MAX_MEMORY,
           f"memory must be an integer number of ticks in [0, {MAX_MEMORY}], got {s.memory!r}")
    _check(isinstance(s.extrapolate, bool), f"extrapolate must be true or false, got {s.extrapolate!r}")
    _check(isinstance(s.predictive_tracking, bool),
           f"predictive_tracking must be true or false, got {s.predictive_tracking!r}")
    _check(isinstance(s.forget_unanswered, bool),
           f"forget_unanswered must be true or false, got {s.forget_unanswered!r}")
    net = s.network
    _probability("network.loss", net.loss)
    for name in ("latency", "jitter", "decision_time"):
        value = getattr(net, name)
        _finite(f"network.{name}", value)
        _check(value >= 0, f"network.{name} must be >= 0, got {value}")
    _check(0 < net.decision_time <= s.dt,
           f"network.decision_time must be in (0, dt={s.dt}], got {net.decision_time}")
    if net.burst is not None:
        for name in ("p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"):
            _probability(f"network.burst.{name}", getattr(net.burst, name))
        _check(net.loss == 0.0, f"network.loss must be 0 when network.burst is set (the bursty model "
                                f"replaces it: give loss_good and loss_bad instead), got {net.loss}")
    _check(net.delay_model in DELAY_MODELS,
           f"network.delay_model must be one of {', '.join(DELAY_MODELS)}, got {net.delay_model!r}")
    _check(net.radio in RADIOS, f"network.radio must be one of {', '.join(RADIOS)}, got {net.radio!r}")
    # On the soft radio a neighbour within cr is heard with probability 1/2 to 1: its silence is
    # not evidence that it has gone (docs/decisions.md #26).
    _check(not s.forget_unanswered or net.radio == "disc",
           "forget_unanswered needs network.radio disc (on the soft radio a silent neighbour within "
           "cr may simply not have been received)")
    _finite("network.radio_width", net.radio_width)
    _check(net.radio_width > 0, f"network.radio_width must be > 0 (metres), got {net.radio_width}")
    table = net.delay_table
    _check(len(table) != 1 and len(table) <= MAX_DELAY_TABLE,
           f"network.delay_table must be empty or hold 2 to {MAX_DELAY_TABLE} quantiles, got {len(table)}")
    for value in table:
        _finite("network.delay_table entries", value)
        _check(value >= 0, f"network.delay_table entries must be >= 0 seconds, got {value}")
    _check(all(a <= b for a, b in zip(table, table[1:], strict=False)),
           "network.delay_table must be non-decreasing (quantiles at probabilities 0..1)")
    _check(isinstance(net.delay_groups, int) and not isinstance(net.delay_groups, bool)
           and 0 <= net.delay_groups <= s.robots,
           f"network.delay_groups must be an integer in [0, robots = {s.robots}] (0: a delay_table "
           f"draw per message), got {net.delay_groups!r}")
    _probability("network.command_loss", net.command_loss)
    return s


COVERAGE_SCRATCH = "the coverage scratch"
COVERAGE_CELLS = "the coverage cell lists"
PAIR_TABLES = "the n x n tables of each running trial"
BROKER_TABLES = "the broker's n x n tables and pair lists"
AGENT_MEMORY = "the agents' memory of every robot"
AGENT_SPARSE = "the agents' remembered positions and velocities"
# Parts that allocate a whole block but touch its pages only as far as they are written (the
# operating system gives untouched pages no memory): counted against all memory the run
# reserves, not against the memory available. The agents' rows are small blocks (one per
# robot) that cannot fail at once: counted against neither.
RESERVED_PARTS = (COVERAGE_SCRATCH,)
SPARSE_PARTS = (AGENT_SPARSE,)
# The ideal engine takes world.local_step's step from this many robots (LOCAL_MIN_N there;
# tests/world/test_memory_need.py holds the two equal and the choice equal to local_step_applies).
LOCAL_STEP_MIN_N = 64
# Bytes per robot of one running trial besides its tables (world.engine.simulate_trial): last
# positions, forces, search headings, estimates and mask; and per remembered state, the history
# of positions and velocities. The local step adds its rows and grids (LOCAL_*) and its lists
# (_local_lists).
TRIAL_ROBOT_BYTES = 57
TRIAL_HISTORY_BYTES = 32
LOCAL_ROBOT_BYTES = 57  # the robots' grid (cell, item, x, y; a start per cell), gathered rows
LOCAL_TARGET_BYTES = 40  # the targets' grid
# The broker on the virtual clock holds per robot its state and, each tick, the messages of
# one phase (Python objects: the wire structs of every robot and their lists); measured, with
# the lists of who heard whom, by tests/world/test_memory_need.py.
BROKER_ROBOT_BYTES = 60 * 1024


def local_step(s: Scenario, estimates: bool = False) -> bool:
    """Whether run_ideal(s, estimates=estimates) takes the local step (world.engine.local_step_applies
    with cells=None): any network, memory and strategy, no estimates, and at least
    LOCAL_STEP_MIN_N robots."""
    return not estimates and s.robots >= LOCAL_STEP_MIN_N


def _cell_candidates(points: int, queries: int, reach: float, extent: float) -> float:
    """How many points ``queries`` uniformly spread queries meet in their 3 x 3 cells of a
    metrics.cells grid of ``points`` points with ``reach`` over ``extent`` metres (its side,
    and its cap of about 4 cells a point, as build_grid sets them)."""
    side = reach * (1.0 + 1e-9)
    limit = max(1.0, math.sqrt(4 * max(points, 1)))
    if extent / side > limit:
        side = extent / limit
    cells = (int(extent / side) + 1) ** 2
    return queries * points * min(1.0, 9.0 / cells)


def _local_lists(s: Scenario) -> int:
    """Bytes of the local step's lists at their peak in a tick (world.local_step.local_lists):
    the candidates of the cell search within cr beside the pairs it keeps, then who hears whom
    and who senses what, this tick's beside the last tick's, at uniform positions."""
    from world.network import SOFT_EPSILON  # the soft radio's cut-off (world.network.radio_reach)

    n, m, area, cr, k = s.robots, s.targets, s.arena_size ** 2, s.comm_radius, s.memory
    reach, heard_within = cr, cr
    if s.network.radio != "disc":  # candidates out to the reach; heard, rarely beyond cr + 2 w
        reach = cr + s.network.radio_width * math.log(1.0 / SOFT_EPSILON - 1.0)
        heard_within = cr + 2.0 * s.network.radio_width
    heard = n * min(n, 1.0 + math.pi * heard_within ** 2 * n / area)  # itself included
    sensed = n * min(m, math.pi * s.sensing_radius ** 2 * m / area)
    candidates = max(_cell_candidates(n, n, reach, s.arena_size),
                     _cell_candidates(m, n, s.sensing_radius, s.arena_size))
    lists = candidates + 2 * heard + 2 * sensed
    if k > 0:  # each robot's reports (responder, tick sent, answered), last tick's and this one's,
        # and the late responses held per arrival slot
        lists += 2 * 3 * heard + 2 * (k + 1) * heard
        if s.strategy == "acmommt":  # what each report said it observed: K + 1 ticks' sensed lists
            lists += (k + 1) * sensed
    return int(8 * lists)


def coverage_memory(s: Scenario) -> tuple[str, int]:
    """(what, bytes) of one exact coverage computation of ``s`` (metrics.coverage).

    Below metrics.coverage.CELL_MIN_N robots: the all-pairs scratch (COVERAGE_SCRATCH,
    work_rows: ~96 n^2 bytes), reserved whole but touched only as far as discs overlap. From
    there on the cell-list kernel (COVERAGE_CELLS) allocates O(n) whatever the discs overlap
    and touches the grid and its flags (about 72 n bytes) and only the rows its busiest circle
    needs (metrics.coverage_cells.cells_memory).
    """
    from metrics.coverage import CELL_MIN_N, work_rows  # the kernels' own sizes
    from metrics.coverage_cells import cells_memory

    n = s.robots
    if n < CELL_MIN_N:
        return COVERAGE_SCRATCH, work_rows.py_func(n) * 6 * 8
    return COVERAGE_CELLS, cells_memory(n)[1]


def _pair_tables(s: Scenario, local: bool) -> int:
    """Bytes of one running trial's n x n and n x m tables (world.engine.simulate_trial)."""
    n, m, h = s.robots, s.targets, s.memory
    bursty = n * n if s.network.burst is not None else 0  # the link states, on either step
    if local:
        return bursty
    # known, link states, answered (bool); arrival, mem_sent, unused_delay (8 bytes each);
    # sensed and est_observed (bool, n x m)
    tables = 3 * n * n + 3 * 8 * n * n + 2 * n * m
    if h > 0:  # the in-flight queue of late responses: (memory + 1) x n x n sent ticks and delays
        tables += 16 * (h + 1) * n * n
    if s.strategy == "acmommt":  # what each remembered report said it observed
        tables += (h + 1) * n * m
    return tables


def _broker_tables(s: Scenario, clock: str) -> int:
    """Bytes of the broker's n x n tables and per-pair lists (runtime.broker): on the disc radio
    lists over the pairs within cr (no n x n table on the virtual clock with memory 0 and
    independent loss); on the soft radio every pair is within reach."""
    n, h = s.robots, s.memory
    tables = n * n if s.network.burst is not None else 0  # link states
    if clock == "wall":  # what was delivered per pair, and its delay
        tables += 9 * n * n
    if h > 0:  # the in-flight queue and, each tick, who is heard from with what sent tick and arrival
        tables += 16 * (h + 1) * n * n + 16 * n * n
    # per pair within reach: the neighbour list (8 bytes), the request lists (sender, delay: 16),
    # the response columns (responders, requesters, request delays, arrivals, on time: 33) and
    # the decoded lists of who answered whom (a Python int and its slot: ~36)
    if s.network.radio != "disc":
        return tables + 93 * n * n
    pairs = n * min(n, 1.0 + math.pi * s.comm_radius ** 2 * n / s.arena_size ** 2)
    return int(tables + 93 * pairs + 8 * _cell_candidates(n, n, s.comm_radius, s.arena_size))


def memory_need(s: Scenario, engine: str, *, trials_at_once: int = 1, threads: int = 1,
                recorded_states: int = 0, estimates: bool = False, clock: str = "virtual",
                agents: bool = True) -> dict[str, int]:
    """Bytes a run of ``s`` allocates beyond the interpreter and its imports, at its peak,
    roughly, by what they hold (tests/world/test_memory_need.py measures real runs within 2x).

    ``engine`` "ideal": ``trials_at_once`` trials share one compiled batch (their initial
    states, per-step series and search tables are allocated together, the states twice: as
    built and stacked) and ``threads`` of them run at once, each with its rows, its n x n tables
    on the all-pairs step (memory >= 1, the soft radio, ``estimates``; bursty link states on
    either step) and a coverage computation (coverage_memory). "networked" (``clock``
    "virtual" or "wall"): the broker's n x n tables (bursty link states, the wall clock's
    deliveries, memory's in-flight queue, the soft radio's lists over every pair), its state
    and messages per robot, one coverage computation, and the agents' memory of every other
    robot (each robot's n-sized rows in runtime.robot; ``agents`` False: not on this machine, e.g.
    a broker alone whose agents run elsewhere). ``recorded_states``: trajectory states kept
    (steps + 1 per recorded trial).

    The all-pairs coverage scratch (COVERAGE_SCRATCH) is reserved whole but its pages are
    touched only as far as sensing discs overlap; the agents' remembered positions and
    velocities (AGENT_SPARSE) only for the robots they hear from; everything else is written
    through.
    """
    n, m, steps = s.robots, s.targets, s.steps
    coverage, scratch = coverage_memory(s)
    if engine == "ideal":
        batch = max(1, min(trials_at_once, s.trials))
        running = min(batch, max(1, threads))
        local = local_step(s, estimates)
        rows = (TRIAL_ROBOT_BYTES + TRIAL_HISTORY_BYTES * (s.memory + 1)) * n
        if local:
            rows += LOCAL_ROBOT_BYTES * n + LOCAL_TARGET_BYTES * m + _local_lists(s)
        states = 48 * n + 32 * m + 8 * n * s.search_legs  # positions, velocities, headings, turns, searches
        parts = {
            "the per-step observation and coverage series": 2 * 8 * batch * steps,
            "the trials' initial states and search-heading tables": batch * 2 * states,
            "the rows and neighbour lists of each running trial": running * rows,
            PAIR_TABLES: running * _pair_tables(s, local),
            coverage: running * scratch,
        }
    else:
        parts = {
            "the per-step observation and coverage series": 2 * 8 * steps,
            BROKER_TABLES: _broker_tables(s, clock),
            "the broker's state and messages per robot": BROKER_ROBOT_BYTES * n,
            coverage: scratch,
        }
        if agents:
            # runtime.robot.RobotAgent: last report ticks (8 bytes), mask and answered (1 each)
            parts[AGENT_MEMORY] = 10 * n * n
            parts[AGENT_SPARSE] = 48 * n * n  # positions, velocities, estimates: 16 bytes each
    parts["the recorded trajectories"] = recorded_states * (n + m) * 2 * 8
    return parts


def check_memory(s: Scenario, engine: str, available: int, total: int | None = None, **need) -> None:
    """ConfigError (one line) if the memory the run writes exceeds ``available`` bytes, or all it
    reserves exceeds ``total`` (the machine's memory and swap: such an allocation fails at once)."""
    parts = memory_need(s, engine, **need)
    written = {k: v for k, v in parts.items() if k not in RESERVED_PARTS + SPARSE_PARTS}
    largest = max(written, key=written.get)
    what = f"({s.robots} robots, {s.targets} targets, {s.steps} steps)"
    _check(sum(written.values()) <= available,
           f"this run needs about {sum(written.values()) / 2**30:,.1f} GiB of memory, mostly {largest} "
           f"{what}, and {available / 2**30:,.1f} GiB is available: use fewer robots, steps or trials")
    reserved = sum(v for k, v in parts.items() if k not in SPARSE_PARTS)
    _check(total is None or reserved <= total,
           f"this run reserves about {reserved / 2**30:,.1f} GiB of memory, mostly {COVERAGE_SCRATCH} "
           f"of about 96 n^2 bytes per running trial {what}, more than this machine's "
           f"{(total or 0) / 2**30:,.1f} GiB of memory and swap: use fewer robots")


def arena_for_density(robots: int, density: float) -> float:
    """Side (m) of the square arena that holds ``robots`` at ``density`` robots per 100 x 100 m.

    n = m = 1000 at the paper's density 12 gives 912.87 m: every robot and target has, on
    average, the neighbourhood it has in the paper's 100 m arena with 12 of each.
    """
    _finite("density", density)
    _check(density > 0, f"density must be > 0 (robots per 100 x 100 m; the paper's largest swarm is "
                        f"{PAPER_DENSITY:g}), got {density}")
    return DENSITY_AREA_SIDE * math.sqrt(robots / density)


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Build and validate a Scenario from a plain mapping (TOML/JSON); ConfigError on any problem.

    Besides the Scenario fields the mapping may give ``density`` (robots per 100 x 100 m)
    instead of ``arena_size``: the arena is then sized for the robot count
    (:func:`arena_for_density`).
    """
    data = dict(data)
    density = data.pop("density", None)
    _check(density is None or "arena_size" not in data,
           "give density or arena_size, not both: density sizes the arena for the robot count")
    try:
        scenario = msgspec.convert(data, Scenario, strict=False)
    except msgspec.ValidationError as exc:
        raise ConfigError(f"invalid configuration: {exc}") from None
    if density is None:
        return validate(scenario)
    _check(isinstance(density, (int, float)) and not isinstance(density, bool),
           f"density must be a number > 0 (robots per 100 x 100 m), got {density!r}")
    _check(isinstance(scenario.robots, int) and scenario.robots >= 1,
           f"robots must be an integer in [1, {MAX_ENTITIES}], got {scenario.robots}")
    arena = arena_for_density(scenario.robots, float(density))
    try:
        return validate(msgspec.structs.replace(scenario, arena_size=arena))
    except ConfigError as exc:
        raise ConfigError(f"{exc} (arena_size {arena:.6g} m from density {density:g} robots per "
                          f"100 x 100 m with {scenario.robots} robots)") from None


def scenario_to_dict(s: Scenario) -> dict[str, Any]:
    """Plain mapping of a Scenario (saved next to every run's results)."""
    return msgspec.to_builtins(s)
