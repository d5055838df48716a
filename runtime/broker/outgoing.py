"""What the broker sends: each step's messages to every node, batched, and End to all."""

from __future__ import annotations

from typing import Any

import numpy as np
import zenoh

from runtime import wire
from runtime.broker.admission import Node
from runtime.broker.delivery import sensed_lists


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
        """Step 1: every live robot's pose and the targets it senses (ids ascending), found
        as lists (runtime.broker.delivery.sensed_lists) and kept for validation and for the
        responses that report them (``_hist_targets``, one slot per remembered tick)."""
        pos, vel, tpos = self._pos, self._vel, self._tpos
        offsets, ids = sensed_lists(pos, tpos, self.s.sensing_radius)
        o = offsets.tolist()
        ids_l, tx, ty = ids.tolist(), tpos[ids, 0].tolist(), tpos[ids, 1].tolist()
        targets = [ids_l[o[i]:o[i + 1]] for i in range(pos.shape[0])]
        self._targets_now = targets
        self._hist_targets[tick % len(self._hist_targets)] = targets  # what its reports of this tick say
        px, py = pos[:, 0].tolist(), pos[:, 1].tolist()
        vx, vy = vel[:, 0].tolist(), vel[:, 1].tolist()
        self._px, self._py, self._vx, self._vy = px, py, vx, vy  # what entries must echo
        heading = self._heading.tolist()
        now = tick * self.s.dt
        failed = self.failed
        wall = self.clock == "wall"
        batch = []
        for node in self.nodes.values():
            robots = node.robots
            if failed:  # wall clock: a robot that may come back keeps being told its state
                robots = [i for i in robots if i not in failed or (wall and failed[i] != "disconnected")]
            items = [wire.RobotSensing(robot=i, x=px[i], y=py[i], vx=vx[i], vy=vy[i], heading=heading[i],
                                       target_ids=targets[i], target_x=tx[o[i]:o[i + 1]],
                                       target_y=ty[o[i]:o[i + 1]]) for i in robots]
            if items:
                batch.append((node, wire.Sensing(trial=trial, tick=tick, time=now, robots=items)))
        self._send_all(batch)

    def _live_robots(self, node: Node) -> list[int]:
        alive = self._alive
        return node.robots if not self.failed else [i for i in node.robots if alive[i]]

    def _deliver_requests(self, trial: int, tick: int, offsets: np.ndarray, sender: np.ndarray,
                          delay: np.ndarray) -> None:
        """Step 2 (virtual clock): each live robot's requests (runtime.broker.delivery.request_lists)."""
        o = offsets.tolist()
        s, x, y = sender.tolist(), self._pos[sender, 0].tolist(), self._pos[sender, 1].tolist()
        d = delay.tolist()
        # What each robot heard, as its honest Response's ``to`` will list it (the check).
        self._senders_heard = heard = [s[o[j]:o[j + 1]] for j in range(self.s.robots)]
        batch = []
        for node in self.nodes.values():
            items = [wire.Heard(robot=j, senders=heard[j], x=x[o[j]:o[j + 1]], y=y[o[j]:o[j + 1]],
                                arrival=d[o[j]:o[j + 1]]) for j in self._live_robots(node)]
            if items:
                batch.append((node, wire.RequestDelivery(trial=trial, tick=tick, robots=items)))
        self._send_all(batch)

    def _deliver_responses(self, trial: int, tick: int, requester: np.ndarray, responder: np.ndarray,
                           sent: np.ndarray, arrival: np.ndarray) -> None:
        """Step 3 (virtual clock): the responses each live robot hears at its decision point,
        pairs sorted by requester then responder (the responder's state as of tick ``sent``)."""
        offsets = np.zeros(self.s.robots + 1, dtype=np.int64)
        np.cumsum(np.bincount(requester, minlength=self.s.robots), out=offsets[1:])
        o = offsets.tolist()
        f = self._heard_lists(responder, sent, arrival)
        j, x, y, vx, vy = f["senders"], f["x"], f["y"], f["vx"], f["vy"]
        s, a, tg = f["sent"], f["arrival"], f["targets"]
        batch = []
        for node in self.nodes.values():
            items = [wire.HeardResponses(robot=i, senders=j[o[i]:o[i + 1]], x=x[o[i]:o[i + 1]],
                                         y=y[o[i]:o[i + 1]], vx=vx[o[i]:o[i + 1]], vy=vy[o[i]:o[i + 1]],
                                         sent=s[o[i]:o[i + 1]], arrival=a[o[i]:o[i + 1]],
                                         targets=tg[o[i]:o[i + 1]]) for i in self._live_robots(node)]
            if items:
                batch.append((node, wire.ResponseDelivery(trial=trial, tick=tick, robots=items)))
        self._send_all(batch)

    def _heard_lists(self, senders: np.ndarray, sent: np.ndarray, arrival: np.ndarray) -> dict[str, list]:
        """The fields of HeardResponses for responses of ``senders`` sent at ticks ``sent``: each
        sender's state and the targets it sensed (as validated against its response) then."""
        slot = sent % self._hist_pos.shape[0]
        pos = self._hist_pos[slot, senders]
        vel = self._hist_vel[slot, senders]
        hist = self._hist_targets
        slots = len(hist)
        j_l = senders.tolist()
        if slots == 1:
            targets = [hist[0][j] for j in j_l]
        else:
            targets = [hist[k % slots][j] for k, j in zip(sent.tolist(), j_l, strict=True)]
        return dict(senders=j_l, x=pos[:, 0].tolist(), y=pos[:, 1].tolist(), vx=vel[:, 0].tolist(),
                    vy=vel[:, 1].tolist(), sent=sent.tolist(), arrival=arrival.tolist(), targets=targets)

    def _heard_responses(self, robot: int, senders: np.ndarray, sent: np.ndarray,
                         arrival: np.ndarray) -> wire.HeardResponses:
        """Responses to ``robot`` (the wall clock sends them one at a time)."""
        return wire.HeardResponses(robot=robot, **self._heard_lists(senders, sent, arrival))
