"""The world broker over real Zenoh sessions (broker and agents as tasks of the test's loop).

Equivalence with the ideal engine (trajectories, metric series and message counters bit for
bit), injected loss (independent and bursty) and latency, determinism, validation of hostile
input, the join handshake, and failing (not hanging) when an agent dies.
"""

import asyncio
import math
import signal
import subprocess
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest

from runtime import wire
from runtime.agent import AgentNode
from runtime.broker import STAT_NAMES, Broker, BrokerError
from runtime.local import free_port, run_in_process
from runtime.transport import client_config, declare_reliable_publisher, open_session, router_config
from world.config import GilbertElliott, NetworkModel, Scenario
from world.engine import run_ideal
from world.network import COUNTER_NAMES

ROOT = Path(__file__).resolve().parents[2]
STAT = {name: k for k, name in enumerate(STAT_NAMES)}


def assert_same_as_ideal(s: Scenario, broker: Broker) -> None:
    ideal = run_ideal(s, record=True)
    assert len(broker.trials) == s.trials
    for r in broker.trials:
        k = r.trial
        np.testing.assert_array_equal(r.robot_positions, ideal.robot_positions[k])
        np.testing.assert_array_equal(r.target_positions, ideal.target_positions[k])
        np.testing.assert_array_equal(r.observation_series, ideal.observation_series[k])
        np.testing.assert_array_equal(r.coverage_series, ideal.coverage_series[k])
        assert r.observation == ideal.observation[k] and r.coverage == ideal.coverage[k]
        for c, name in enumerate(COUNTER_NAMES):
            assert int(r.counters[c]) == int(ideal.messages[name][k]), name
        assert int(r.counters[STAT["invalid"]]) == 0


@pytest.mark.timeout(120)
@pytest.mark.parametrize("strategy", ["ldrt", "apf", "sn"])
@pytest.mark.parametrize("seed", [0, 1, 2])
async def test_perfect_network_equals_the_ideal_engine(strategy, seed):
    s = Scenario(robots=6, targets=6, strategy=strategy, seed=seed, duration=150.0, trials=2)
    broker = await run_in_process(s, robots_per_node=2)
    assert_same_as_ideal(s, broker)
    # every robot heard every neighbour in range, and nothing was late or lost
    r = broker.trials[0].counters
    assert r[STAT["responses_delivered"]] == r[STAT["requests_in_range"]] > 0


@pytest.mark.timeout(120)
@pytest.mark.parametrize("strategy, network", [
    ("ldrt", NetworkModel(loss=0.3)),
    ("apf", NetworkModel(loss=0.3)),
    ("sn", NetworkModel(loss=0.3)),
    ("ldrt", NetworkModel(burst=GilbertElliott(p_good_to_bad=0.1, p_bad_to_good=0.3))),
    ("ldrt", NetworkModel(latency=0.2, jitter=0.2)),
    ("apf", NetworkModel(loss=0.1, latency=0.1, jitter=0.4, decision_time=0.6)),
], ids=["ldrt-loss", "apf-loss", "sn-loss", "ldrt-burst", "ldrt-latency", "apf-loss-latency"])
async def test_lossy_network_equals_the_ideal_engine_under_the_same_model(strategy, network):
    s = Scenario(robots=6, targets=6, strategy=strategy, seed=4, duration=150.0, trials=2,
                 network=network)
    broker = await run_in_process(s, robots_per_node=3)
    assert_same_as_ideal(s, broker)


@pytest.mark.timeout(120)
@pytest.mark.parametrize("strategy, memory, extrapolate, network", [
    ("ldrt", 3, False, NetworkModel(loss=0.3, latency=0.2, jitter=0.6)),
    ("ldrt", 2, True, NetworkModel(latency=0.5, jitter=0.5)),
    ("apf", 0, False, NetworkModel(radio="soft", radio_width=4.0)),
    ("ldrt", 4, True, NetworkModel(radio="soft", latency=0.3, jitter=0.4,
                                   burst=GilbertElliott(p_good_to_bad=0.1, p_bad_to_good=0.3))),
    ("apf", 1, True, NetworkModel(delay_table=(0.05, 0.2, 0.9), command_loss=0.1)),
], ids=["ldrt-memory3-loss-latency", "ldrt-memory2-extrapolate-latency", "apf-soft-radio",
        "ldrt-memory4-extrapolate-soft-burst", "apf-delay-table-command-loss"])
async def test_memory_and_soft_radio_equal_the_ideal_engine(strategy, memory, extrapolate, network):
    s = Scenario(robots=6, targets=6, strategy=strategy, seed=8, duration=150.0, trials=2,
                 memory=memory, extrapolate=extrapolate, network=network)
    broker = await run_in_process(s, robots_per_node=2)
    assert_same_as_ideal(s, broker)
    if memory:  # late responses did arrive in later ticks and were used
        assert sum(int(r.counters[STAT["responses_late"]]) for r in broker.trials) > 0


@pytest.mark.timeout(120)
async def test_unicycle_and_uniform_target_speeds_equal_the_ideal_engine():
    s = Scenario(robots=5, targets=7, dynamics="unicycle", target_speed="uniform", seed=9,
                 duration=150.0, network=NetworkModel(loss=0.2))
    assert_same_as_ideal(s, await run_in_process(s, robots_per_node=1))


@pytest.mark.timeout(120)
@pytest.mark.parametrize("wall", ["stay", "reflect"])
async def test_both_search_wall_rules_equal_the_ideal_engine(wall):
    # Eq. 9 as printed pushes robots off their targets, so they search most of the time and
    # often into a wall: the rule matters here, and each agent applies it from its own pose.
    s = Scenario(robots=6, targets=4, attraction="literal", search_wall=wall, seed=5,
                 duration=150.0, trials=2)
    assert_same_as_ideal(s, await run_in_process(s, robots_per_node=2))
    other = run_ideal(s.replace(search_wall="reflect" if wall == "stay" else "stay"), record=True)
    assert not np.array_equal(other.robot_positions, run_ideal(s, record=True).robot_positions)


def binomial_99(p: float, n: int) -> tuple[float, float]:
    half = 2.5758 * math.sqrt(p * (1 - p) / n)
    return p - half, p + half


@pytest.mark.timeout(120)
@pytest.mark.parametrize("p", [0.2, 0.5])
async def test_injected_loss_rate_is_within_the_binomial_99_interval(p):
    s = Scenario(robots=6, targets=6, seed=21, duration=400.0, network=NetworkModel(loss=p))
    broker = await run_in_process(s, robots_per_node=2)
    c = broker.trials[0].counters
    draws = int(c[STAT["requests_in_range"]] + c[STAT["responses_sent"]])
    lost = int(c[STAT["requests_lost"]] + c[STAT["responses_lost"]])
    lo, hi = binomial_99(p, draws)
    assert draws > 2000 and lo <= lost / draws <= hi, (lost, draws)
    # lost requests are never answered; everything not lost arrives (no latency)
    assert c[STAT["responses_sent"]] == c[STAT["requests_delivered"]] == \
        c[STAT["requests_in_range"]] - c[STAT["requests_lost"]]
    assert c[STAT["responses_delivered"]] == c[STAT["responses_sent"]] - c[STAT["responses_lost"]]
    assert 0.0 <= broker.trials[0].observation <= 100.0
    print(f"loss p={p}: measured {lost / draws:.4f} over {draws} messages (99% interval "
          f"[{lo:.4f}, {hi:.4f}]), observation {broker.trials[0].observation:.2f} %")


@pytest.mark.timeout(120)
async def test_bursty_loss_matches_its_stationary_rate():
    ge = GilbertElliott(p_good_to_bad=0.05, p_bad_to_good=0.25, loss_good=0.0, loss_bad=1.0)
    s = Scenario(robots=6, targets=6, seed=22, duration=600.0, network=NetworkModel(burst=ge))
    broker = await run_in_process(s, robots_per_node=6)
    c = broker.trials[0].counters
    draws = int(c[STAT["requests_in_range"]] + c[STAT["responses_sent"]])
    rate = (c[STAT["requests_lost"]] + c[STAT["responses_lost"]]) / draws
    stationary = ge.p_good_to_bad / (ge.p_good_to_bad + ge.p_bad_to_good)  # P(bad) * loss_bad
    # Losses are correlated in time (mean bad spell 4 ticks), so the spread is wider than a
    # binomial one; 40% relative still tells 1/6 apart from, e.g., 0.05 or 0.5.
    assert abs(rate - stationary) < 0.4 * stationary, (rate, stationary)
    assert 0.0 <= broker.trials[0].observation <= 100.0
    print(f"bursty: measured loss {rate:.4f} over {draws} messages, stationary {stationary:.4f}; "
          f"observation {broker.trials[0].observation:.2f} %")


@pytest.mark.timeout(120)
async def test_late_responses_are_counted_and_miss_the_decision():
    s = Scenario(robots=6, targets=6, seed=23, duration=300.0,
                 network=NetworkModel(latency=0.1, jitter=0.3, decision_time=0.5))
    broker = await run_in_process(s, robots_per_node=2)
    c = broker.trials[0].counters
    assert c[STAT["responses_late"]] > 0 and c[STAT["requests_late"]] == 0  # 0.4 < 0.5
    assert c[STAT["responses_delivered"]] == c[STAT["responses_sent"]] - c[STAT["responses_late"]]
    # a run where everything arrives in time moves differently: the late ones were missed
    on_time = await run_in_process(s.replace(network=NetworkModel()), robots_per_node=2)
    assert not np.array_equal(broker.trials[0].robot_positions, on_time.trials[0].robot_positions)
    print(f"latency: {c[STAT['responses_late']]} of {c[STAT['responses_sent']]} responses late; "
          f"observation {broker.trials[0].observation:.2f} % (on time: {on_time.trials[0].observation:.2f} %)")


@pytest.mark.timeout(120)
async def test_virtual_time_is_deterministic_whatever_the_process_layout():
    s = Scenario(robots=7, targets=5, seed=31, duration=200.0,
                 network=NetworkModel(loss=0.25, latency=0.1, jitter=0.5))
    runs = [await run_in_process(s, robots_per_node=per) for per in (1, 3, 7)]
    first = runs[0].trials[0]
    for other in runs[1:]:
        t = other.trials[0]
        np.testing.assert_array_equal(t.robot_positions, first.robot_positions)
        np.testing.assert_array_equal(t.counters[:STAT["wire_received"]], first.counters[:STAT["wire_received"]])
        assert t.observation == first.observation and t.coverage == first.coverage


@pytest.mark.timeout(60)
async def test_wall_clock_runs_and_says_it_is_not_deterministic():
    s = Scenario(robots=4, targets=4, seed=1, duration=30.0)
    broker = await run_in_process(s, robots_per_node=2, clock="wall", time_scale=100.0)
    c = broker.trials[0].counters
    assert c[STAT["commands_applied"]] + c[STAT["commands_missing"]] == 4 * 30
    assert c[STAT["commands_applied"]] > 0 and c[STAT["invalid"]] == 0
    assert broker.clock == "wall"


# --- hostile input, join handshake, dying agents -------------------------------------------


@pytest.mark.timeout(120)
async def test_invalid_messages_are_dropped_counted_and_change_nothing():
    s = Scenario(robots=4, targets=4, seed=41, duration=120.0, network=NetworkModel(loss=0.1))
    clean = await run_in_process(s, robots_per_node=2)

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    run = "hostile"
    router = open_session(router_config([endpoint]))
    sessions = [open_session(client_config([endpoint])) for _ in range(3)]
    try:
        broker = Broker(router, s, run, record_trials=1, log=lambda line: None)
        nodes = [AgentNode(sessions[0], run, [0, 1]), AgentNode(sessions[1], run, [2, 3])]
        attacker = sessions[2]
        victim_up = declare_reliable_publisher(attacker, wire.up_key(run, nodes[0].node))
        join = declare_reliable_publisher(attacker, wire.join_key(run))
        stranger = declare_reliable_publisher(attacker, wire.up_key(run, "stranger"))
        garbage = [
            (victim_up, b"\x00\xffnot msgpack"),
            (victim_up, msgspec.msgpack.encode({"type": "commands", "trial": 0, "tick": 0})),
            (victim_up, wire.encode(wire.Commands(trial=0, tick=10**6, commands=[
                wire.Command(robot=0, fx=1e9, fy=0.0)]))),
            (victim_up, wire.encode(wire.Requests(trial=0, tick=10**6, requests=[
                wire.Request(robot=3, x=0.0, y=0.0)]))),
            (stranger, wire.encode(wire.Commands(trial=0, tick=0, commands=[]))),
            (join, wire.encode(wire.Commands(trial=0, tick=0, commands=[]))),
        ]

        async def attack():
            await broker_started.wait()
            while True:
                for publisher, payload in garbage:
                    publisher.put(payload)
                await asyncio.sleep(0.002)

        broker_started = asyncio.Event()
        broker.on_event = lambda name, data: broker_started.set() if name == "started" else None
        async with asyncio.TaskGroup() as group:
            main = group.create_task(broker.run())
            for node in nodes:
                group.create_task(node.run())
            attacking = group.create_task(attack())
            await main
            attacking.cancel()
    finally:
        for session in sessions:
            session.close()
        router.close()
    r = broker.trials[0]
    np.testing.assert_array_equal(r.robot_positions, clean.trials[0].robot_positions)
    assert r.observation == clean.trials[0].observation
    for reason in ("undecodable", "wrong_tick", "unknown_node", "not_a_join"):
        assert broker.invalid_reasons[reason] > 0, dict(broker.invalid_reasons)
    assert 0 < r.counters[STAT["invalid"]] <= broker.invalid_total
    assert sum(broker.invalid_reasons.values()) == broker.invalid_total


async def _raw_join(endpoint, run, join):
    """Send one Join from a bare session and return the broker's answer."""
    from runtime.transport import Inbox, Subscriptions
    session = open_session(client_config([endpoint]))
    inbox = Inbox(asyncio.get_running_loop())
    subs = Subscriptions(session, inbox)
    try:
        subs.subscribe(wire.down_key(run, join.node))
        publisher = declare_reliable_publisher(session, wire.join_key(run))
        async with asyncio.timeout(10):
            while True:
                publisher.put(wire.encode(join))
                try:
                    async with asyncio.timeout(0.2):
                        _, _, payload = await inbox.get()
                        return wire.decode_down(payload)
                except TimeoutError:
                    continue
    finally:
        subs.close()
        session.close()


@pytest.mark.timeout(60)
async def test_join_handshake_rejects_what_it_cannot_accept():
    s = Scenario(robots=3, targets=2, duration=20.0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    try:
        broker = Broker(router, s, "hs", join_timeout=20, log=lambda line: None)
        running = asyncio.create_task(broker.run())
        answer = await _raw_join(endpoint, "hs", wire.Join(schema=99, node="old", robots=[0]))
        assert type(answer) is wire.Reject and "schema version 99" in answer.reason
        answer = await _raw_join(endpoint, "hs", wire.Join(schema=wire.SCHEMA_VERSION, node="big",
                                                           robots=[2, 3]))
        assert type(answer) is wire.Reject and "in 0..2" in answer.reason
        answer = await _raw_join(endpoint, "hs", wire.Join(schema=wire.SCHEMA_VERSION, node="a",
                                                           robots=[0, 1]))
        assert type(answer) is wire.Welcome and answer.scenario == s and answer.robots == [0, 1]
        answer = await _raw_join(endpoint, "hs", wire.Join(schema=wire.SCHEMA_VERSION, node="b",
                                                           robots=[1, 2]))
        assert type(answer) is wire.Reject and "1 already joined from node a" in answer.reason
        running.cancel()
        with pytest.raises(asyncio.CancelledError):
            await running
    finally:
        router.close()


@pytest.mark.timeout(60)
async def test_join_timeout_names_the_missing_robots():
    s = Scenario(robots=5, targets=2, duration=20.0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    client = open_session(client_config([endpoint]))
    node_task = None
    try:
        broker = Broker(router, s, "jt", join_timeout=1.0, log=lambda line: None)
        node_task = asyncio.create_task(AgentNode(client, "jt", [0, 1, 3], join_timeout=5).run())
        with pytest.raises(BrokerError, match=r"robot\(s\) 2, 4 never joined"):
            await broker.run()
        # the agent is told why and stops
        async with asyncio.timeout(5):
            reason = await node_task
        assert "2, 4 never joined" in reason
    finally:
        if node_task is not None:
            node_task.cancel()
        client.close()
        router.close()


@pytest.mark.timeout(60)
async def test_a_killed_agent_is_marked_failed_instead_of_hanging():
    s = Scenario(robots=3, targets=3, duration=100000.0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    agent = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "agent", "--connect", endpoint,
                              "--ids", "0-2", "--run-id", "kill"], cwd=ROOT, stderr=subprocess.PIPE)
    try:
        ticking = asyncio.Event()
        all_failed = asyncio.Event()

        def on_event(name, data):
            if name == "tick" and data[1] == 20:
                ticking.set()
            if name == "failure" and len(broker.failures) == 3:
                all_failed.set()

        broker = Broker(router, s, "kill", join_timeout=30, step_timeout=30, on_event=on_event,
                        log=lambda line: None)
        running = asyncio.create_task(broker.run())
        async with asyncio.timeout(30):
            await ticking.wait()
        agent.send_signal(signal.SIGKILL)
        async with asyncio.timeout(10):  # liveliness notices within milliseconds
            await all_failed.wait()
        assert [(f["robot"], f["reason"]) for f in broker.failures] == [
            (0, "disconnected"), (1, "disconnected"), (2, "disconnected")]
        assert not running.done()  # the run goes on without them (issue 5)
        running.cancel()
        with pytest.raises(asyncio.CancelledError):
            await running
    finally:
        agent.kill()
        agent.wait()
        router.close()


# --- counters that tell the truth (issue 11) -------------------------------------------------


@pytest.mark.timeout(60)
async def test_wall_clock_requests_longer_than_a_tick_are_expired_not_delivered():
    # latency 1.5 s > dt = 1 s: every request arrives after its tick ended (20 ticks/s).
    s = Scenario(robots=4, targets=4, seed=1, duration=20.0, comm_radius=140.0,
                 network=NetworkModel(latency=1.5, decision_time=0.5))
    broker = await run_in_process(s, robots_per_node=2, clock="wall", time_scale=20.0)
    c = broker.trials[0].counters
    assert c[STAT["requests_in_range"]] > 0
    assert c[STAT["requests_delivered"]] == 0 and c[STAT["responses_sent"]] == 0
    assert c[STAT["requests_expired"]] == c[STAT["requests_in_range"]] - c[STAT["requests_lost"]]
    assert c[STAT["invalid"]] == 0  # nothing honest was called invalid


@pytest.mark.timeout(60)
async def test_wall_clock_dead_robots_are_not_missing_commands_and_leaving_is_disconnected():
    s = Scenario(robots=4, targets=4, seed=2, duration=60.0)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))
    sessions = [open_session(client_config([endpoint])) for _ in range(2)]
    try:
        broker = Broker(router, s, "leave", clock="wall", time_scale=20.0, log=lambda line: None)
        stay, go = AgentNode(sessions[0], "leave", [0, 1]), AgentNode(sessions[1], "leave", [2, 3])
        ticked = asyncio.Event()
        broker.on_event = lambda name, data: ticked.set() if name == "tick" and data[1] == 10 else None
        async with asyncio.TaskGroup() as group:
            main = group.create_task(broker.run())
            group.create_task(stay.run())
            leaving = group.create_task(go.run())
            await ticked.wait()
            leaving.cancel()  # the node stops and says Leave
            await main
    finally:
        for session in sessions:
            session.close()
        router.close()
    assert [(f["robot"], f["reason"]) for f in broker.failures] == [(2, "disconnected"), (3, "disconnected")]
    k = broker.failures[0]["tick"]
    c = broker.trials[0].counters
    # Live robots only: 4 per tick before the failure, 2 after.
    assert c[STAT["commands_applied"]] + c[STAT["commands_missing"]] == 4 * k + 2 * (s.steps - k)
    assert c[STAT["invalid"]] == 0
    record = broker.trials[0]
    assert record.robots_failed == 2 and record.robots_live_at_end == 2 and not record.failed
