"""The broker's state stream over real Zenoh sessions: a viewer sees every tick it is sent, the
links it shows are the broker's deliveries, the end is announced, and watching changes nothing."""

import asyncio

import numpy as np
import pytest

from runtime.agent import AgentNode
from runtime.broker import Broker
from runtime.local import free_port
from runtime.transport import client_config, open_session, router_config
from runtime.viewer.feed import StateFeed
from tests.runtime.test_broker import assert_same_as_ideal
from world.config import NetworkModel, Scenario


async def watched_mission(s: Scenario, state_rate: float | None, viewers: int = 1):
    """Broker, one agent node and ``viewers`` StateFeeds on one router; returns (broker, feeds,
    every state each feed took)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    clients = [open_session(client_config([endpoint])) for _ in range(viewers + 1)]
    try:
        broker = Broker(router, s, "watched", record_trials=s.trials, state_rate=state_rate)
        feeds = [StateFeed(c, "watched") for c in clients[1:]]
        seen: list[list] = [[] for _ in feeds]
        for feed, log in zip(feeds, seen, strict=True):
            take = feed._take

            def recording(payload, take=take, feed=feed, log=log):
                take(payload)
                log.append(feed.state)
            feed._take = recording
        followers = [asyncio.create_task(f.run()) for f in feeds]
        node = AgentNode(clients[0], "watched", list(range(s.robots)))
        async with asyncio.TaskGroup() as group:
            group.create_task(broker.run())
            # The robots join once every viewer sees the broker's token: their subscriptions,
            # declared before it, have reached the router by then.
            while feeds and not all(f.broker_seen for f in feeds):
                await asyncio.sleep(0.005)
            group.create_task(node.run())
        for _ in range(200):  # the End state is on its way
            if all(f.state is not None and f.state.status == "ended" for f in feeds):
                break
            await asyncio.sleep(0.01)
        for task in followers:
            task.cancel()
        await asyncio.gather(*followers, return_exceptions=True)
        return broker, feeds, seen
    finally:
        for client in clients:
            client.close()
        router.close()


@pytest.mark.timeout(120)
async def test_a_viewer_sees_every_tick_and_the_links_the_broker_delivered():
    s = Scenario(robots=5, targets=4, duration=60, seed=8, network=NetworkModel(loss=0.3))
    broker, (feed,), (states,) = await watched_mission(s, state_rate=1e9)
    running = [st for st in states if st.status == "running"]
    assert [st.tick for st in running] == list(range(s.steps))
    assert states[-1].status == "ended" and states[-1].reason == "done"
    record = broker.trials[0]
    for st in running[:5]:  # positions shown are those at the tick's start
        np.testing.assert_array_equal(np.column_stack([st.robot_x, st.robot_y]), record.robot_positions[st.tick])
    heard_pairs = sum(len(st.heard) // 2 for st in running)
    assert heard_pairs == running[-1].messages["responses_delivered"] > 0
    lost_pairs = sum(len(st.lost) // 2 for st in running)
    assert lost_pairs == running[-1].messages["requests_in_range"] - heard_pairs > 0
    assert running[-1].observation_mean == pytest.approx(record.observation)
    assert feed.snapshot()["status"] == "mission ended: done"


@pytest.mark.timeout(120)
async def test_watching_changes_nothing_and_the_rate_is_capped():
    s = Scenario(robots=4, targets=4, duration=200, seed=3, network=NetworkModel(loss=0.2, latency=0.1))
    broker, _feeds, (states,) = await watched_mission(s, state_rate=5.0)
    assert_same_as_ideal(s, broker)
    # 200 virtual ticks take well under a second here: at most 5 a second (plus the last
    # tick and the end) reach the viewer.
    assert 2 <= len(states) < 60 and states[-2].tick == s.steps - 1


@pytest.mark.timeout(120)
async def test_no_viewer_no_states_built():
    s = Scenario(robots=3, targets=2, duration=30, seed=1)
    broker, _feeds, _seen = await watched_mission(s, state_rate=1e9, viewers=0)
    assert broker._state.published == 1  # only the end, which goes out in any case
    assert_same_as_ideal(s, broker)
