"""A node whose session expired and came back is told what became of its robots, even when its
token is back before its subscription to its down key (the order a reconnecting client
re-declares them in is not guaranteed): the broker repeats the Failed notice.

Deterministic: a hand-made node over a real Zenoh session declares its token again, then
subscribes to its down key only 0.6 s later, and must still get the notice.
"""

from __future__ import annotations

import asyncio
import queue
import secrets

import pytest
import zenoh

from runtime import wire
from runtime.agent import AgentNode
from runtime.broker import Broker
from runtime.local import free_port
from runtime.transport import client_config, open_session, router_config
from world.config import Scenario

pytestmark = pytest.mark.timeout(60)


async def test_a_node_back_after_its_session_expired_is_told_even_if_it_subscribes_late():
    s = Scenario(robots=2, targets=2, duration=100_000, dt=1.0)  # long: the test stops it
    run = f"r{secrets.token_hex(4)}"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    ours = open_session(client_config([endpoint]))
    victim = open_session(client_config([endpoint]))
    got: queue.Queue = queue.Queue()
    try:
        broker = Broker(router, s, run, step_timeout=5.0, join_timeout=20.0)
        agent = AgentNode(ours, run, [1], join_timeout=20.0)
        name = "victim"
        subscriber = victim.declare_subscriber(wire.down_key(run, name),
                                               lambda sample: got.put(sample.payload.to_bytes()))
        token = victim.liveliness().declare_token(wire.node_token_key(run, name))
        up = victim.declare_publisher(wire.up_key(run, name))
        tasks = [asyncio.ensure_future(broker.run()), asyncio.ensure_future(agent.run())]
        join = wire.encode(wire.Join(schema=wire.SCHEMA_VERSION, node=name, robots=[0]))
        for _ in range(80):  # until welcomed
            up.put(join)
            await asyncio.sleep(0.25)
            if any(type(wire.decode_down(p)) is wire.Welcome for p in list(got.queue)):
                break
        while not broker.running:
            await asyncio.sleep(0.05)
        # The session "expires": the token goes, and with it (as for a frozen process) the
        # subscription; robot 0 is failed as disconnected.
        subscriber.undeclare()
        token.undeclare()
        while 0 not in broker.failed:
            await asyncio.sleep(0.05)
        assert broker.failed[0] == "disconnected"
        # Back: the token first, the subscription 0.6 s later.
        token = victim.liveliness().declare_token(wire.node_token_key(run, name))
        await asyncio.sleep(0.6)
        while not got.empty():
            got.get()
        subscriber = victim.declare_subscriber(wire.down_key(run, name),
                                               lambda sample: got.put(sample.payload.to_bytes()))
        notice = None
        for _ in range(60):  # up to 6 s
            await asyncio.sleep(0.1)
            while not got.empty():
                msg = wire.decode_down(got.get())
                if type(msg) is wire.Failed and 0 in msg.robots:
                    notice = msg
            if notice is not None:
                break
        assert notice is not None, "the node that came back was never told its robot failed"
        assert notice.reason == "disconnected"
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for session in (victim, ours, router):
            try:
                session.close()
            except zenoh.ZError:
                pass
