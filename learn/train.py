"""A small learner that fits a 2-core machine: an evolution strategy over the shared MLP.

OpenAI-style ES (Salimans et al. 2017): each iteration draws ``population`` antithetic pairs of
Gaussian perturbations of the policy's parameters (swarm.policy), scores each perturbed policy
by the mean of eq. 1 over ``episodes`` trials of the training seed (every candidate on the same
trials, so the comparison is paired) and moves the parameters along the rank-weighted sum of the
perturbations with Adam. All candidates of an iteration run as one batch of worlds
(learn.batch), each world with its own candidate's parameters. The centre policy is scored on
the same trials each iteration: that is the learning curve.

Deterministic: iteration k draws its perturbations from SeedSequence(seed, spawn_key=(k,)) and
uses trials [k E, (k + 1) E) of the scenario's seed; a checkpoint after every iteration
(``checkpoint.npz``) holds the parameters, Adam's moments and the curve, so a resumed run
continues exactly where the interrupted one stopped.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

import msgspec
import numpy as np

from learn.batch import BatchedWorlds, policy_rows
from swarm.policy import Policy, new_policy, parameter_count, save_policy
from world.config import ConfigError, Scenario, scenario_to_dict


class TrainConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The learner's settings (the scenario is separate)."""

    iterations: int = 50
    population: int = 8  # antithetic pairs per iteration
    episodes: int = 2  # trials each candidate is scored on
    hidden: tuple[int, ...] = (16,)
    activation: str = "tanh"
    sigma: float = 0.1  # perturbation scale
    learning_rate: float = 0.05
    max_targets: int | None = None  # the observation's slots; None: min(m, 4) (learn.batch)
    max_neighbours: int | None = None  # None: min(n - 1, 4)
    seed: int = 0  # the learner's own draws (initial parameters, perturbations)


def check_train_config(c: TrainConfig) -> TrainConfig:
    """ConfigError (one line) naming a bad setting."""
    for name, low in (("iterations", 1), ("population", 1), ("episodes", 1), ("max_targets", 0),
                      ("max_neighbours", 0), ("seed", 0)):
        value = getattr(c, name)
        if value is None and name.startswith("max_"):
            continue
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            raise ConfigError(f"{name} must be an integer >= {low}, got {value!r}")
    if not c.hidden or any(not isinstance(h, int) or h < 1 for h in c.hidden):
        raise ConfigError(f"hidden must be one or more layer widths >= 1, got {c.hidden!r}")
    if c.activation not in ("tanh", "relu"):
        raise ConfigError(f"activation must be one of tanh, relu, got {c.activation!r}")
    for name in ("sigma", "learning_rate"):
        value = getattr(c, name)
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise ConfigError(f"{name} must be a number > 0, got {value!r}")
    return c


def score(worlds: BatchedWorlds, sizes: np.ndarray, activation: int, params: np.ndarray, candidate: np.ndarray,
          trials: np.ndarray) -> np.ndarray:
    """Mean eq. 1 over the mission of each world (B,), world b driven by params[candidate[b]]."""
    worlds.reset(trials=trials)
    total = np.zeros(worlds.batch)
    forces = np.zeros((worlds.batch, worlds.robots, 2))
    done = False
    while not done:
        policy_rows(worlds.obs, sizes, params, candidate, activation, worlds.force_max, forces)
        _, _, done = worlds.step(forces)
        total += worlds.team
    return total / worlds.steps


class Progress(NamedTuple):
    """The learning curve so far."""

    iteration: np.ndarray  # int[k]
    centre: np.ndarray  # float[k]: the centre policy's mean eq. 1 on the iteration's trials
    population: np.ndarray  # float[k]: the candidates' mean


def initial_parameters(sizes, seed: int) -> np.ndarray:
    """The learner's starting point: weights ~ N(0, 1/fan_in), biases 0, from its own seed."""
    init = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**32 - 1,)))
    theta = np.zeros(parameter_count(list(sizes)))
    offset = 0
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        theta[offset:offset + a * b] = init.normal(0.0, 1.0 / np.sqrt(a), a * b)
        offset += a * b + b
    return theta


def _sizes(c: TrainConfig, width: int) -> list[int]:
    return [width, *c.hidden, 2]


def train(s: Scenario, c: TrainConfig, out: Path, *, resume: bool = False, progress: bool = True,
          on_iteration=None) -> tuple[Policy, Progress]:
    """Train, writing ``out``/checkpoint.npz after every iteration and ``out``/policy.npz at the end.

    ``resume``: continue from out/checkpoint.npz (same scenario and settings, else ConfigError).
    """
    from tqdm import tqdm

    c = check_train_config(c)
    out.mkdir(parents=True, exist_ok=True)
    pairs, episodes = c.population, c.episodes
    candidates = 2 * pairs + 1  # + the centre
    worlds = BatchedWorlds(s, candidates * episodes, max_targets=c.max_targets, max_neighbours=c.max_neighbours)
    sizes = np.asarray(_sizes(c, worlds.observation_size), dtype=np.int64)
    count = parameter_count(sizes.tolist())
    activation = 0 if c.activation == "tanh" else 1
    settings = json.dumps({"scenario": scenario_to_dict(worlds.scenario), "train": msgspec.to_builtins(c)},
                          sort_keys=True)
    checkpoint = out / "checkpoint.npz"
    if resume and checkpoint.exists():
        with np.load(checkpoint, allow_pickle=False) as f:
            if str(f["settings"]) != settings:
                raise ConfigError(f"cannot resume from {checkpoint}: it was made with other settings "
                                  "(scenario or learner); use another --out")
            theta, m, v = f["theta"].copy(), f["m"].copy(), f["v"].copy()
            curve = [list(f["iteration"]), list(f["centre"]), list(f["population"])]
    else:
        theta = initial_parameters(sizes, c.seed)
        m, v = np.zeros(count), np.zeros(count)
        curve = [[], [], []]
    start = len(curve[0])
    candidate = np.repeat(np.arange(candidates), episodes)
    ranks = np.arange(2 * pairs)
    bar = tqdm(total=c.iterations, initial=start, desc="train", unit="it", disable=not progress, leave=False)
    beta1, beta2 = 0.9, 0.999
    for k in range(start, c.iterations):
        rng = np.random.default_rng(np.random.SeedSequence(c.seed, spawn_key=(k,)))
        eps = rng.standard_normal((pairs, count))
        params = np.concatenate([theta + c.sigma * eps, theta - c.sigma * eps, theta[None]])
        trials = np.tile(np.arange(k * episodes, (k + 1) * episodes), candidates)
        scores = score(worlds, sizes, activation, params, candidate, trials).reshape(candidates, episodes).mean(1)
        fitness = scores[:-1]
        # centred ranks in [-0.5, 0.5] (robust to the scale of the objective)
        order = np.empty(2 * pairs)
        order[np.argsort(fitness, kind="stable")] = ranks
        weights = order / max(2 * pairs - 1, 1) - 0.5
        grad = (weights[:pairs] - weights[pairs:]) @ eps / (2 * pairs * c.sigma)
        m = beta1 * m + (1 - beta1) * grad
        v = beta2 * v + (1 - beta2) * grad * grad
        step = c.learning_rate * (m / (1 - beta1 ** (k + 1))) / (np.sqrt(v / (1 - beta2 ** (k + 1))) + 1e-8)
        theta = theta + step
        curve[0].append(k)
        curve[1].append(float(scores[-1]))
        curve[2].append(float(fitness.mean()))
        np.savez(checkpoint.with_suffix(".tmp.npz"), theta=theta, m=m, v=v, settings=np.str_(settings),
                 iteration=np.asarray(curve[0], dtype=np.int64), centre=np.asarray(curve[1]),
                 population=np.asarray(curve[2]))
        checkpoint.with_suffix(".tmp.npz").replace(checkpoint)
        bar.update(1)
        bar.set_postfix(centre=f"{scores[-1]:.3f}")
        if on_iteration is not None:
            on_iteration(k)
    bar.close()
    policy = new_policy(sizes, c.activation, worlds.max_targets, worlds.max_neighbours, theta)
    save_policy(out / "policy.npz", policy)
    curve_out = Progress(np.asarray(curve[0], dtype=np.int64), np.asarray(curve[1]), np.asarray(curve[2]))
    return policy, curve_out


def policy_score(s: Scenario, policy: Policy, trials: np.ndarray) -> np.ndarray:
    """Mean eq. 1 over the mission of each given trial of ``s`` under ``policy`` (float[len(trials)])."""
    worlds = BatchedWorlds(s, len(trials), max_targets=policy.max_targets, max_neighbours=policy.max_neighbours)
    return score(worlds, policy.sizes, policy.activation, policy.params[None], np.zeros(len(trials), dtype=np.int64),
                 np.asarray(trials))


def learning_curve_figure(curve: Progress, path: Path, title: str = "") -> None:
    """The centre policy's and the population's mean eq. 1 per iteration, as a picture."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(curve.iteration, 100 * curve.centre, label="centre policy")
    ax.plot(curve.iteration, 100 * curve.population, label="population mean", alpha=0.7)
    ax.set_xlabel("iteration")
    ax.set_ylabel("observation (eq. 1, %)")
    ax.set_title(title or "evolution strategy: learning curve")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def curve_rows(curve: Progress) -> list[dict[str, Any]]:
    """The curve as rows (for a CSV)."""
    return [{"iteration": int(i), "centre": float(c), "population": float(p)}
            for i, c, p in zip(curve.iteration, curve.centre, curve.population, strict=True)]
