"""Robot agents: the force equals the ideal engine's call bit for bit; join and failure paths."""

import asyncio

import numpy as np
import pytest

from runtime import wire
from runtime.agent import AgentError, AgentNode, RobotAgent
from runtime.local import free_port
from runtime.transport import (
    DATA,
    Inbox,
    Subscriptions,
    client_config,
    declare_reliable_publisher,
    open_session,
    router_config,
)
from swarm.control import control_force, control_params
from world.config import Scenario
from world.search import search_headings


@pytest.mark.parametrize("strategy", ["ldrt", "apf", "sn"])
def test_decision_equals_the_ideal_engines_masked_call(strategy):
    # The ideal engine passes every robot and target with masks; the agent passes only what it
    # received, in id order. The float sums must agree exactly.
    s = Scenario(robots=8, targets=7, strategy=strategy, seed=11)
    p = control_params(s)
    rng = np.random.default_rng(5)
    for tick in range(40):
        pos = rng.uniform(0, 60, size=(8, 2))
        vel = rng.uniform(-3, 3, size=(8, 2))
        tgt = rng.uniform(0, 60, size=(7, 2))
        # Heard neighbours lie within cr (the disc radio): the agent drops any believed beyond.
        known = (rng.random(8) < 0.6) & (np.hypot(*(pos - pos[0]).T) <= s.comm_radius)
        known[0] = False
        sensed = rng.random(7) < (0.5 if tick % 3 else 0.0)  # some ticks: searching
        heading = search_headings(s.seed, 0, 0, s.search_legs)[tick // s.search_leg_steps]
        expected = control_force(pos[0], vel[0], pos, known, tgt, sensed, heading, p)

        agent = RobotAgent(0, s)
        ids = np.flatnonzero(sensed)[::-1]  # deliberately not in id order
        agent.on_sensing(0, tick, wire.RobotSensing(
            robot=0, x=float(pos[0, 0]), y=float(pos[0, 1]), vx=float(vel[0, 0]), vy=float(vel[0, 1]),
            heading=0.0, target_ids=ids.tolist(), target_x=tgt[ids, 0].tolist(),
            target_y=tgt[ids, 1].tolist()))
        senders = np.flatnonzero(known)[::-1]
        half = len(senders) // 2  # responses may come in several deliveries
        for part in (senders[:half], senders[half:]):
            agent.on_responses(responses(part, pos[part], vel[part], tick))
        command = agent.decide()
        assert (command.fx, command.fy) == expected


def _searching(robot, x, y):
    return wire.RobotSensing(robot=robot, x=x, y=y, vx=0.0, vy=0.0, heading=0.0,
                             target_ids=[], target_x=[], target_y=[])


@pytest.mark.parametrize("wall", ["stay", "reflect"])
def test_agent_mirrors_the_wall_rule_from_its_own_positions(wall):
    # A robot on the west wall whose leg-0 heading points west: with "reflect" it turns east
    # and keeps the mirrored heading for the rest of the leg, off the wall; the next leg starts
    # from its own table again. With "stay" it keeps pushing west.
    s = Scenario(robots=1, targets=1, seed=3, search_wall=wall)
    table = search_headings(s.seed, 0, 0, s.search_legs)
    leg0 = float(table[0])
    agent = RobotAgent(0, s)
    x_wall = 0.0 if np.cos(leg0) < 0 else s.arena_size  # the wall this heading points into
    agent.on_sensing(0, 0, _searching(0, x_wall, 50.0))
    on_wall = agent.decide()
    agent.on_sensing(0, 1, _searching(0, 50.0, 50.0))
    later = agent.decide()
    agent.on_sensing(0, s.search_leg_steps, _searching(0, 50.0, 50.0))
    next_leg = agent.decide()
    outward = np.sign(np.cos(leg0))
    if wall == "reflect":
        assert np.sign(on_wall.fx) == -outward and np.sign(later.fx) == -outward
        assert on_wall.fy == pytest.approx(3.0 * np.sin(leg0))
    else:
        assert np.sign(on_wall.fx) == outward and np.sign(later.fx) == outward
    assert (next_leg.fx, next_leg.fy) == pytest.approx((3.0 * np.cos(table[1]), 3.0 * np.sin(table[1])))


def responses(senders, pos, vel, sent, robot=0):
    """A delivery of the reports of ``senders`` (positions and velocities per sender)."""
    senders = list(np.atleast_1d(senders))
    pos, vel = np.reshape(pos, (-1, 2)), np.reshape(vel, (-1, 2))
    sent = list(np.broadcast_to(sent, len(senders)))
    return wire.HeardResponses(robot=robot, senders=[int(j) for j in senders], x=pos[:, 0].tolist(),
                               y=pos[:, 1].tolist(), vx=vel[:, 0].tolist(), vy=vel[:, 1].tolist(),
                               sent=[int(t) for t in sent], arrival=[0.0] * len(senders))


def test_answers_every_request_with_its_own_coordinates_and_velocity():
    agent = RobotAgent(3, Scenario())
    agent.on_sensing(0, 0, wire.RobotSensing(robot=3, x=1.25, y=2.5, vx=-0.5, vy=2.0, heading=0,
                                             target_ids=[], target_x=[], target_y=[]))
    response = agent.on_requests(wire.Heard(robot=3, senders=[0, 4, 7], x=[0.0] * 3, y=[0.0] * 3,
                                            arrival=[0.1] * 3))
    assert response == wire.Response(robot=3, x=1.25, y=2.5, vx=-0.5, vy=2.0, to=[0, 4, 7])


def sensing(x, y, vx=0.0, vy=0.0):
    return wire.RobotSensing(robot=0, x=x, y=y, vx=vx, vy=vy, heading=0.0, target_ids=[],
                             target_x=[], target_y=[])


def repulsion(s, own, other):
    """Hand-computed APF force of one neighbour on a searching robot at rest (eq. 8 plus the
    search steering, weights 1)."""
    p = control_params(s)
    d = np.hypot(other[0] - own[0], other[1] - own[1])
    heading = search_headings(s.seed, 0, 0, s.search_legs)[0]
    f = p.beta * (d - p.comm_radius) / d
    return (f * (other[0] - own[0]) + p.max_speed * np.cos(heading) / p.dt,
            f * (other[1] - own[1]) + p.max_speed * np.sin(heading) / p.dt)


@pytest.mark.parametrize("memory", [0, 1, 3])
def test_a_neighbour_heard_last_tick_is_used_with_age_1_only_with_memory(memory):
    s = Scenario(robots=2, strategy="apf", memory=memory)
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 4, sensing(10.0, 10.0))
    agent.on_responses(responses(1, [20.0, 10.0], [0.0, 0.0], 4))
    agent.decide()
    agent.on_sensing(0, 5, sensing(10.0, 10.0))  # tick 5: robot 1's response is lost
    agent.on_responses(responses([], [], [], 5))
    command = agent.decide()
    alone = RobotAgent(0, s)
    alone.on_sensing(0, 5, sensing(10.0, 10.0))
    searching = alone.decide()
    if memory >= 1:  # used at its tick-4 position, age 1
        assert (command.fx, command.fy) == pytest.approx(repulsion(s, (10.0, 10.0), (20.0, 10.0)), abs=1e-12)
        assert (command.fx, command.fy) != (searching.fx, searching.fy)
    else:  # K = 0: forgotten, as in the paper's exchange
        assert command == searching


def test_a_report_older_than_k_ticks_is_not_used():
    s = Scenario(robots=2, strategy="apf", memory=2)
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 0, sensing(10.0, 10.0))
    agent.on_responses(responses(1, [20.0, 10.0], [0.0, 0.0], 0))
    for tick, used in ((1, True), (2, True), (3, False)):
        agent.on_sensing(0, tick, sensing(10.0, 10.0))
        command = agent.decide()
        alone = RobotAgent(0, s)
        alone.on_sensing(0, tick, sensing(10.0, 10.0))
        assert (command != alone.decide()) == used, tick


def test_a_late_response_becomes_memory_for_the_next_tick():
    s = Scenario(robots=2, strategy="apf", memory=1)
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 0, sensing(10.0, 10.0))
    alone = agent.decide()  # decided before robot 1's response came (wall clock)
    agent.on_responses(responses(1, [20.0, 10.0], [0.0, 0.0], 0))  # late: after the decision
    agent.on_sensing(0, 1, sensing(10.0, 10.0))
    command = agent.decide()
    assert (command.fx, command.fy) == pytest.approx(repulsion(s, (10.0, 10.0), (20.0, 10.0)), abs=1e-12)
    assert command != alone
    # K = 0: the same late response changes nothing
    forgetful = RobotAgent(0, s.replace(memory=0))
    forgetful.on_sensing(0, 0, sensing(10.0, 10.0))
    forgetful.decide()
    forgetful.on_responses(responses(1, [20.0, 10.0], [0.0, 0.0], 0))
    forgetful.on_sensing(0, 1, sensing(10.0, 10.0))
    assert forgetful.decide() == alone


def test_extrapolation_advances_a_remembered_position_by_velocity_times_age():
    s = Scenario(robots=2, strategy="apf", memory=3, extrapolate=True)
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 0, sensing(10.0, 10.0))
    agent.on_responses(responses(1, [20.0, 10.0], [1.5, -0.5], 0))  # heading away at (1.5, -0.5)
    agent.on_sensing(0, 2, sensing(10.0, 10.0))  # age 2: believed at (23, 9)
    command = agent.decide()
    assert (command.fx, command.fy) == pytest.approx(repulsion(s, (10.0, 10.0), (23.0, 9.0)), abs=1e-12)


def test_a_fresh_response_resets_the_age_and_an_older_one_never_overwrites():
    s = Scenario(robots=2, strategy="apf", memory=3, extrapolate=True)
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 0, sensing(10.0, 10.0))
    agent.on_responses(responses(1, [20.0, 10.0], [1.0, 0.0], 0))
    agent.on_sensing(0, 2, sensing(10.0, 10.0))
    agent.on_responses(responses(1, [15.0, 10.0], [1.0, 0.0], 2))  # fresh: age 0, no extrapolation
    agent.on_responses(responses(1, [28.0, 10.0], [1.0, 0.0], 1))  # a late one of tick 1: older, ignored
    command = agent.decide()
    assert (command.fx, command.fy) == pytest.approx(repulsion(s, (10.0, 10.0), (15.0, 10.0)), abs=1e-12)


def test_a_remembered_neighbour_believed_beyond_cr_is_not_a_neighbour():
    s = Scenario(robots=2, strategy="apf", memory=5, extrapolate=True)
    agent = RobotAgent(0, s)
    agent.on_sensing(0, 0, sensing(10.0, 10.0))
    agent.on_responses(responses(1, [35.0, 10.0], [3.0, 0.0], 0))  # 25 m away, moving off at 3 m/s
    agent.on_sensing(0, 2, sensing(10.0, 10.0))  # believed at 31 m > cr = 30 m
    alone = RobotAgent(0, s)
    alone.on_sensing(0, 2, sensing(10.0, 10.0))
    assert agent.decide() == alone.decide()


class FakeBroker:
    """A router that answers Join with a fixed reply and can vanish (for the failure paths)."""

    def __init__(self, reply):
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        self.session = open_session(router_config([self.endpoint]))
        self.reply = reply

    async def serve(self, run):
        inbox = Inbox(asyncio.get_running_loop())
        subs = Subscriptions(self.session, inbox)
        subs.subscribe(wire.join_key(run))
        subs.subscribe(wire.all_up_keys(run))  # agents send Join on their own up key
        subs.declare_token(wire.broker_token_key(run))
        try:
            while True:
                kind, key, payload = await inbox.get()
                if kind != DATA:
                    continue
                join = wire.decode_up(payload)
                publisher = declare_reliable_publisher(self.session, wire.down_key(run, join.node))
                publisher.put(wire.encode(self.reply(join)))
                publisher.undeclare()
        finally:
            subs.close()

    def close(self):
        self.session.close()


@pytest.mark.timeout(30)
async def test_a_rejected_join_ends_the_agent_with_the_reason():
    broker = FakeBroker(lambda join: wire.Reject(node=join.node, reason="robot 0 already joined"))
    client = open_session(client_config([broker.endpoint]))
    serving = asyncio.create_task(broker.serve("r1"))
    try:
        with pytest.raises(AgentError, match="robot 0 already joined"):
            await AgentNode(client, "r1", [0], join_timeout=10).run()
    finally:
        serving.cancel()
        client.close()
        broker.close()


@pytest.mark.timeout(30)
async def test_no_broker_is_a_clear_timeout():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_session(router_config([endpoint]))  # a router, but no broker on this run id
    client = open_session(client_config([endpoint]))
    try:
        with pytest.raises(AgentError, match=r"no answer from a broker on run 'nobody' within 0.5 s"):
            await AgentNode(client, "nobody", [0, 1], join_timeout=0.5).run()
    finally:
        client.close()
        router.close()


@pytest.mark.timeout(30)
async def test_the_broker_vanishing_ends_the_agent():
    s = Scenario(robots=1)
    broker = FakeBroker(lambda join: wire.Welcome(schema=wire.SCHEMA_VERSION, run="r2", node=join.node,
                                                  robots=join.robots, scenario=s, clock="virtual",
                                                  time_scale=1.0, deadline=2.0, first_deadline=10.0))
    client = open_session(client_config([broker.endpoint]))
    serving = asyncio.create_task(broker.serve("r2"))
    node = AgentNode(client, "r2", [0], join_timeout=10)
    running = asyncio.create_task(node.run())
    try:
        async with asyncio.timeout(10):
            await node.joined.wait()
        serving.cancel()
        broker.close()  # the broker's process "dies": its token disappears
        with pytest.raises(AgentError, match="broker is gone"):
            async with asyncio.timeout(10):
                await running
    finally:
        running.cancel()
        serving.cancel()
        client.close()
        broker.close()


def test_launch_py_agent_warms_up_before_it_opens_its_session(monkeypatch):
    import cli.agent

    calls = []
    monkeypatch.setattr(cli.agent, "warm_up", lambda: calls.append("warm_up"))

    def no_broker(config):
        calls.append("open_session")
        raise cli.agent.TransportError("nobody there")

    monkeypatch.setattr(cli.agent, "open_session", no_broker)
    monkeypatch.setattr(cli.agent, "explain_connect_failure", lambda *a, **k: "nothing listens")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    assert cli.agent.main(["--connect", endpoint, "--ids", "0-1", "--join-timeout", "1"]) == 1
    assert calls == ["warm_up", "open_session"]


def test_a_failure_notice_is_said_and_ends_the_node_when_no_robot_is_left():
    import time

    from runtime.link import BrokerLink

    lines = []
    node = AgentNode(None, "r", [0, 1], node="n", log=lines.append)
    node._link = BrokerLink(3.0, None, time.monotonic)
    node._on_failed(wire.Failed(trial=0, tick=4, robots=[1], reason="unresponsive",
                                detail="no valid Requests entry within 2 s"))
    assert lines == ["agent n: the broker failed robot(s) 1 at trial 0 tick 4: unresponsive "
                     "(no valid Requests entry within 2 s)"]
    with pytest.raises(AgentError, match=r"the broker failed robot\(s\) 0-1: rejected at trial 0 tick 5 "
                                         r"\(wrong_position: \{x\}\)") as error:
        node._on_failed(wire.Failed(trial=0, tick=5, robots=[0], reason="rejected",
                                    detail="wrong_position: {x}"))
    assert error.value.robots == [0, 1]


def test_answers_of_one_robot_in_one_loop_turn_leave_as_one_response():
    # Wall clock: a robot may answer several deliveries before its node's batch leaves.
    sent = []

    class Publisher:
        def put(self, payload):
            sent.append(wire.decode_up(payload))

    node = AgentNode.__new__(AgentNode)
    node._up = Publisher()
    first = wire.Response(robot=2, x=1.0, y=2.0, vx=0.5, vy=-0.5, to=[0])
    second = wire.Response(robot=2, x=1.0, y=2.0, vx=0.5, vy=-0.5, to=[4])
    node._publish((wire.Responses, 0, 7), [first, second])
    assert sent == [wire.Responses(trial=0, tick=7, responses=[
        wire.Response(robot=2, x=1.0, y=2.0, vx=0.5, vy=-0.5, to=[0, 4])])]
