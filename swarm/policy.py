"""A learned policy: a small MLP shared by every robot, its file format and its forward pass.

The policy maps one robot's observation row (swarm.features) to its force. File (``.npz``,
:func:`save_policy` / :func:`load_policy`):

* ``format``: 1;
* ``sizes``: int[L + 1], the layer widths, input first (observation_size) and 2 last;
* ``activation``: "tanh" or "relu", between hidden layers;
* ``W0, b0, ..., W{L-1}, b{L-1}``: float64 weights (sizes[k] x sizes[k+1]) and biases;
* ``max_targets``, ``max_neighbours``: the observation's slots K_t, K_r it was trained with.

The output layer is tanh, scaled by F_max = robot_max_speed / dt: the force is bounded per
component, then capped at F_max and applied by eqs. 10-14 like any strategy's. The forward
pass (:func:`policy_force`) is compiled loops over numpy arrays in a fixed order, one row at a
time: a BLAS matrix product may sum in a different order for one row than for a batch, and
the networked agent (one row) must equal the environment (B x n rows) bit for bit.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

FORMAT = 1
TANH, RELU = 0, 1
ACTIVATIONS = {"tanh": TANH, "relu": RELU}


class PolicyError(ValueError):
    """A policy file is missing, malformed or does not fit the scenario (one line)."""


class Policy(NamedTuple):
    """An MLP as flat arrays compiled code can take."""

    sizes: np.ndarray  # int64[L + 1]
    params: np.ndarray  # float64[parameter_count(sizes)]: W0, b0, W1, b1, ... row-major
    activation: int  # TANH or RELU
    max_targets: int
    max_neighbours: int


def parameter_count(sizes) -> int:
    """Number of weights and biases of an MLP with these layer widths."""
    return int(sum(a * b + b for a, b in zip(sizes[:-1], sizes[1:], strict=True)))


def new_policy(sizes, activation: str, max_targets: int, max_neighbours: int, params=None) -> Policy:
    """A Policy from its widths (zeros, or the flat ``params`` given)."""
    sizes = np.asarray(sizes, dtype=np.int64)
    count = parameter_count(sizes.tolist())
    flat = np.zeros(count) if params is None else np.ascontiguousarray(params, dtype=np.float64)
    if flat.shape != (count,):
        raise PolicyError(f"policy parameters must be {count} numbers for layer sizes {sizes.tolist()}, "
                          f"got {flat.shape}")
    return Policy(sizes, flat, ACTIVATIONS[activation], int(max_targets), int(max_neighbours))


def save_policy(path: str | Path, policy: Policy) -> None:
    """Write ``policy`` as a .npz (format in the module doc)."""
    arrays: dict[str, np.ndarray] = {}
    offset = 0
    sizes = policy.sizes.tolist()
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        arrays[f"W{k}"] = policy.params[offset:offset + a * b].reshape(a, b)
        offset += a * b
        arrays[f"b{k}"] = policy.params[offset:offset + b]
        offset += b
    name = next(k for k, v in ACTIVATIONS.items() if v == policy.activation)
    with open(path, "wb") as f:
        np.savez(f, format=np.int64(FORMAT), sizes=policy.sizes, activation=np.str_(name),
                 max_targets=np.int64(policy.max_targets), max_neighbours=np.int64(policy.max_neighbours),
                 **arrays)


def load_policy(path: str | Path) -> Policy:
    """Read a policy file; PolicyError (one line) if it is not one."""
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except (OSError, ValueError) as exc:
        raise PolicyError(f"cannot read policy file {path}: {exc}") from None
    for key in ("format", "sizes", "activation", "max_targets", "max_neighbours"):
        if key not in data:
            raise PolicyError(f"policy file {path} has no {key!r}: not a policy file (docs/rl.md)")
    if int(data["format"]) != FORMAT:
        raise PolicyError(f"policy file {path} has format {int(data['format'])}, this version reads {FORMAT}")
    activation = str(data["activation"])
    if activation not in ACTIVATIONS:
        raise PolicyError(f"policy file {path}: activation must be one of {', '.join(ACTIVATIONS)}, "
                          f"got {activation!r}")
    sizes = [int(v) for v in data["sizes"]]
    if len(sizes) < 2 or sizes[-1] != 2 or min(sizes) < 1:
        raise PolicyError(f"policy file {path}: sizes must run from the observation size to 2, got {sizes}")
    parts = []
    for k, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        w, bias = data.get(f"W{k}"), data.get(f"b{k}")
        if w is None or bias is None or w.shape != (a, b) or bias.shape != (b,):
            raise PolicyError(f"policy file {path}: W{k} must be {a} x {b} and b{k} {b} long")
        parts += [np.asarray(w, dtype=np.float64).ravel(), np.asarray(bias, dtype=np.float64)]
    return new_policy(sizes, activation, int(data["max_targets"]), int(data["max_neighbours"]),
                      np.concatenate(parts))


@njit(cache=True)
def policy_force(obs, sizes, params, activation, force_max, scratch):
    """(fx, fy) of one observation row through the MLP; scratch: float[2, max(sizes)]."""
    width = sizes[0]
    cur = 0
    scratch[cur, :width] = obs
    offset = 0
    layers = sizes.shape[0] - 1
    for k in range(layers):
        a = sizes[k]
        b = sizes[k + 1]
        nxt = 1 - cur
        for c in range(b):
            scratch[nxt, c] = params[offset + a * b + c]  # the bias, then the inputs in order
        for r in range(a):
            v = scratch[cur, r]
            base = offset + r * b
            for c in range(b):
                scratch[nxt, c] += v * params[base + c]
        offset += a * b + b
        last = k == layers - 1
        for c in range(b):
            z = scratch[nxt, c]
            if last or activation == TANH:
                scratch[nxt, c] = math.tanh(z)
            elif z < 0.0:
                scratch[nxt, c] = 0.0
        cur = nxt
    return force_max * scratch[cur, 0], force_max * scratch[cur, 1]


def check_fits(policy: Policy, observation_width: int, where: str) -> None:
    """PolicyError unless the policy's input width is ``observation_width``."""
    if int(policy.sizes[0]) != observation_width:
        raise PolicyError(f"{where}: the policy takes {int(policy.sizes[0])} inputs, the observation has "
                          f"{observation_width} (max_targets {policy.max_targets}, max_neighbours "
                          f"{policy.max_neighbours})")
