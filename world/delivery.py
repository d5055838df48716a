"""What became of the responses a robot asked for: delivery shares from the message counters.

Every request to a robot in reach (``requests_in_range``) asks for one response. Each ends in
exactly one of four ways (world.network's counters, the same in both engines):

* ``lost``: the request or the response was lost (``requests_lost + responses_lost``);
* ``on_time``: heard at the requester's decision point of its own tick
  (``responses_sent - responses_lost - responses_late``);
* ``late_within_memory``: heard at a later decision point, at most K = ``memory`` ticks after
  it was sent, so a robot that remembers can use it (``responses_late - responses_too_old``);
* ``too_old``: heard more than K ticks after it was sent, never used (``responses_too_old``;
  with K = 0 every late response).

:func:`delivery_shares` gives each as a share of ``requests_in_range``. In the network model
(and on the virtual clock) every delivered request is answered, so the four sum to 1; on the
wall clock a request can expire before it arrives and a failed robot answers nothing, and the
remainder is ``unanswered``.
"""

from __future__ import annotations

from collections.abc import Mapping

SHARE_NAMES = ("on_time", "late_within_memory", "too_old", "lost", "unanswered")


def delivery_counts(counters: Mapping[str, int]) -> dict[str, int]:
    """The responses asked for (``asked``: requests_in_range) and how many ended each way
    (SHARE_NAMES), from a mapping of counter names (world.network.COUNTER_NAMES) to totals."""
    asked = int(counters["requests_in_range"])
    sent, lost, late = (int(counters[k]) for k in ("responses_sent", "responses_lost", "responses_late"))
    too_old = int(counters["responses_too_old"])
    counts = {"on_time": sent - lost - late, "late_within_memory": late - too_old, "too_old": too_old,
              "lost": int(counters["requests_lost"]) + lost}
    counts["unanswered"] = asked - sum(counts.values())
    return {"asked": asked, **counts}


def delivery_shares(counters: Mapping[str, int]) -> dict[str, float]:
    """Shares of the responses asked for (requests_in_range) that were heard on time, late but
    within memory, too old, lost, or never answered (SHARE_NAMES; they sum to 1); all NaN when
    nothing was asked (no robot ever had another in reach)."""
    counts = delivery_counts(counters)
    asked = counts.pop("asked")
    return {name: (value / asked if asked else float("nan")) for name, value in counts.items()}
