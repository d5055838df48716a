"""What a figure's title says about a run: the network it had, in one line."""

from __future__ import annotations

from world.config import Scenario


def network_settings(s: Scenario) -> str:
    """One line naming the network a run had: loss (or bursts), delay, memory, radio, and
    command loss when there is any ("ideal network" for the paper's)."""
    net = s.network
    if net.burst is not None:
        b = net.burst
        loss = (f"bursty loss (good->bad {b.p_good_to_bad:g}, bad->good {b.p_bad_to_good:g}, "
                f"loss {b.loss_good:g}/{b.loss_bad:g})")
    else:
        loss = f"loss {net.loss:g}"
    jitter = f" + {net.jitter:g} s x Exp(1)" if net.delay_model == "exponential" else f" + U[0, {net.jitter:g}) s"
    delay = f"latency {net.latency:g} s" + (jitter if net.jitter else "")
    if net.delay_table:
        delay += " + measured delays"
    radio = "disc radio" if net.radio == "disc" else f"soft radio (width {net.radio_width:g} m)"
    memory = f"memory {s.memory}" + (" extrapolated" if s.extrapolate else "")
    parts = [loss, delay, memory, radio, f"cr {s.comm_radius:g} m"]
    if net.command_loss:
        parts.append(f"command loss {net.command_loss:g}")
    if net.is_perfect and s.memory == 0:
        parts[:2] = ["ideal network"]
    return ", ".join(parts)
