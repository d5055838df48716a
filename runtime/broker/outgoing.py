"""What the broker sends: each step's messages to every node, batched, and End to all."""

from __future__ import annotations

from typing import Any

import numpy as np
import zenoh

from metrics.observation import sensed_targets
from runtime import wire
from runtime.broker.admission import Node


class Outgoing:
    """Broker mixin: encoding and publishing what the nodes are told."""

    def _send(self, node: Node, msg: Any) -> None:
        node.publisher.put(wire.encode(msg))
        self._wire_sent += 1

    def _send_all(self, batch: list[tuple[Node, Any]]) -> None:
        """Encode a whole step's messages first, then put them back to back: Zenoh batches
        consecutive puts (~12 us each) but wakes its transmit thread per put when Python work
        separates them (~60 us each on two busy cores)."""
        payloads = [(node.publisher, wire.encode(msg)) for node, msg in batch]
        for publisher, payload in payloads:
            publisher.put(payload)
        self._wire_sent += len(payloads)

    def _broadcast(self, msg: Any) -> None:
        payload = wire.encode(msg)
        for node in self.nodes.values():
            try:
                node.publisher.put(payload)
                self._wire_sent += 1
            except zenoh.ZError:
                pass

    def _send_sensing(self, trial: int, tick: int) -> None:
        pos, vel, heading = self._pos, self._vel, self._heading
        tpos = self._tpos
        sensed = self._sensed
        sensed_targets(pos, tpos, self.s.sensing_radius, sensed)
        now = tick * self.s.dt
        batch = []
        failed = self.failed
        for node in self.nodes.values():
            items = []
            for i in node.robots:
                if failed and i in failed and (self.clock == "virtual" or failed[i] == "disconnected"):
                    continue  # wall clock: a robot that may come back keeps being told its state
                ids = np.flatnonzero(sensed[i])
                items.append(wire.RobotSensing(
                    robot=i, x=float(pos[i, 0]), y=float(pos[i, 1]), vx=float(vel[i, 0]),
                    vy=float(vel[i, 1]), heading=float(heading[i]), target_ids=ids.tolist(),
                    target_x=tpos[ids, 0].tolist(), target_y=tpos[ids, 1].tolist()))
            if items:
                batch.append((node, wire.Sensing(trial=trial, tick=tick, time=now, robots=items)))
        self._send_all(batch)

    def _heard(self, robot: int, senders: np.ndarray, arrival: np.ndarray) -> wire.Heard:
        return wire.Heard(robot=robot, senders=senders.tolist(), x=self._pos[senders, 0].tolist(),
                          y=self._pos[senders, 1].tolist(), arrival=arrival.tolist())

    def _heard_responses(self, robot: int, senders: np.ndarray, sent: np.ndarray,
                         arrival: np.ndarray) -> wire.HeardResponses:
        """Responses to ``robot``: each sender's state as of its tick ``sent`` (the history)."""
        slot = sent % self._hist_pos.shape[0]
        pos = self._hist_pos[slot, senders]
        vel = self._hist_vel[slot, senders]
        return wire.HeardResponses(robot=robot, senders=senders.tolist(), x=pos[:, 0].tolist(),
                                   y=pos[:, 1].tolist(), vx=vel[:, 0].tolist(), vy=vel[:, 1].tolist(),
                                   sent=sent.tolist(), arrival=arrival.tolist())
