"""The node shell on real sessions: a role in another process, synchronised inputs, garbage."""

from __future__ import annotations

import queue
import signal
import threading
import time

from cross import codec, keys
from cross.messages import Heartbeat, Odometry, Pose, TeamState
from cross.node import Input, OnTick, Output, RoleContext, run_roles
from cross.shutdown import Shutdown
from cross_harness import alive, role_command, wait_for
from cross_roles import Teammates

PING = keys.data_key("blue", 1, "echo", "ping")
PONG = keys.data_key("blue", 1, "echo", "pong")
HEARTBEAT = keys.heartbeat_key("blue", 1, "echo")


def _collect(session, key, cls):
    got: queue.SimpleQueue = queue.SimpleQueue()
    decoder = codec.Decoder()
    sub = session.declare_subscriber(
        key, lambda s: got.put(decoder.decode(str(s.key_expr), s.payload.to_bytes(), cls, str(s.encoding)))
    )
    return sub, got


def _drain(got):
    items = []
    while True:
        try:
            items.append(got.get_nowait())
        except queue.Empty:
            return items


def test_typed_messages_cross_two_processes_and_the_role_stops_cleanly(hub, spawn):
    endpoint, session = hub
    sub, pongs = _collect(session, PONG, Pose)
    hb_sub, beats = _collect(session, HEARTBEAT, Heartbeat)
    proc = spawn(role_command(endpoint, "--team", "blue", "--robot", "1"))
    assert wait_for(lambda: not beats.empty(), 20), "the role never sent a heartbeat"
    pub = session.declare_publisher(PING, encoding=codec.encoding_of(Pose))
    for tick in range(5):
        pub.put(codec.encode(Pose(tick=tick, x_m=float(tick), y_m=0.0, theta_rad=0.0)))
        pong = pongs.get(timeout=5)
        assert (pong.tick, pong.x_m) == (tick, float(tick))
        assert pong.stamp_ns > 0
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(10) == 0


def test_garbage_on_an_input_is_counted_and_the_role_lives_on(hub, spawn):
    endpoint, session = hub
    sub, pongs = _collect(session, PONG, Pose)
    hb_sub, beats = _collect(session, HEARTBEAT, Heartbeat)
    proc = spawn(role_command(endpoint, "--team", "blue", "--robot", "1"))
    assert wait_for(lambda: not beats.empty(), 20)
    for i in range(1000):
        session.put(PING, i.to_bytes(4, "little") * (i % 7), encoding=codec.encoding_of(Pose))
    session.put(PING, codec.encode(Pose(tick=1, x_m=1.0, y_m=0.0, theta_rad=0.0)), encoding=codec.encoding_of(Pose))
    assert pongs.get(timeout=10).tick == 1
    counted = wait_for(lambda: [b for b in _drain(beats) if b.decode_errors == 1000], 5)
    assert counted, "the heartbeat never counted the 1,000 garbage payloads"
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(10) == 0


def _teammates_in_thread(session, deadline_s):
    ctx = RoleContext(team="blue", robot=1, params={"mates": [2, 3], "deadline_s": deadline_s})
    shutdown = Shutdown()
    thread = threading.Thread(target=run_roles, args=(session, [(ctx, Teammates(ctx))], shutdown))
    thread.start()
    return shutdown, thread


def test_a_synchronised_input_uses_exactly_the_lagged_tick_of_each_publisher(hub):
    _, session = hub
    sub, sums = _collect(session, keys.data_key("blue", 1, "teammates", "sum"), Pose)
    shutdown, thread = _teammates_in_thread(session, deadline_s=10.0)
    try:
        mate = {r: keys.data_key("blue", r, "mate", "team") for r in (2, 3)}
        beat = keys.sim_key("blue", 1, "odometry")

        def team(robot, tick):
            session.put(mate[robot], codec.encode(TeamState(tick=tick, team="blue", robot=robot, x_m=100.0 * robot + tick)))

        def odometry(tick):
            session.put(beat, codec.encode(Odometry(tick=tick, x_m=0.0, y_m=0.0, theta_rad=0.0)))

        # Tick 0 needs nothing (lag 1). Robot 2 runs ahead to tick 1 before robot 3 sends tick 0:
        # the step for tick 1 must wait for robot 3 and use both robots' tick 0, not robot 2's newest.
        assert wait_for(lambda: alive(session, keys.liveliness_key("blue", 1, "teammates")), 5)
        odometry(0)
        assert sums.get(timeout=5).y_m == 0.0
        team(2, 0)
        team(2, 1)
        odometry(1)
        assert sums.empty() and not wait_for(lambda: not sums.empty(), 0.3)
        team(3, 0)
        step1 = sums.get(timeout=5)
        assert (step1.tick, step1.x_m, step1.y_m) == (1, 200.0 + 300.0, 2.0)
    finally:
        shutdown.request()
        thread.join(5)


def test_a_late_publisher_past_the_deadline_is_skipped_and_counted(hub):
    _, session = hub
    sub, sums = _collect(session, keys.data_key("blue", 1, "teammates", "sum"), Pose)
    hb_sub, beats = _collect(session, keys.heartbeat_key("blue", 1, "teammates"), Heartbeat)
    shutdown, thread = _teammates_in_thread(session, deadline_s=0.2)
    try:
        assert wait_for(lambda: not beats.empty(), 5)
        session.put(keys.data_key("blue", 2, "mate", "team"), codec.encode(TeamState(tick=4, team="blue", robot=2, x_m=7.0)))
        session.put(keys.sim_key("blue", 1, "odometry"), codec.encode(Odometry(tick=5, x_m=0.0, y_m=0.0, theta_rad=0.0)))
        step = sums.get(timeout=5)
        assert (step.tick, step.x_m, step.y_m) == (5, 7.0, 1.0)
        assert wait_for(lambda: [b for b in _drain(beats) if b.sync_timeouts == 1], 5)
    finally:
        shutdown.request()
        thread.join(5)


class _Slow:
    """Echo that takes 0.3 s over its first step, so a burst piles up behind it."""

    name = "slow"

    def __init__(self):
        self.inputs = {"ping": Input(PING, Pose)}
        self.outputs = {"pong": Output(keys.data_key("blue", 1, "slow", "pong"), Pose)}
        self.trigger = OnTick("ping")
        self.ticks: list[int] = []

    def step(self, tick, inputs):
        if not self.ticks:
            time.sleep(0.3)
        self.ticks.append(tick)
        return {}


def _burst_behind_a_slow_step(session, mode):
    role = _Slow()
    ctx = RoleContext(team="blue", robot=1, mode=mode)
    shutdown = Shutdown()
    thread = threading.Thread(target=run_roles, args=(session, [(ctx, role)], shutdown))
    thread.start()
    try:
        assert wait_for(lambda: alive(session, keys.liveliness_key("blue", 1, "slow")), 5)
        for tick in range(20):
            session.put(PING, codec.encode(Pose(tick=tick, x_m=0.0, y_m=0.0, theta_rad=0.0)))
        assert wait_for(lambda: role.ticks and role.ticks[-1] == 19, 5)
    finally:
        shutdown.request()
        thread.join(5)
    return role.ticks


def test_in_lockstep_every_tick_of_the_trigger_gets_its_step_in_order(hub):
    assert _burst_behind_a_slow_step(hub[1], "lockstep") == list(range(20))


def test_in_realtime_a_late_role_steps_on_the_newest_tick(hub):
    ticks = _burst_behind_a_slow_step(hub[1], "realtime")
    assert ticks[-1] == 19 and len(ticks) < 20


class _Counter:
    """Counts every Pose on ``cross/blue/1/echo/pong`` (a FIFO input) and answers with the count."""

    name = "counter"

    def __init__(self):
        self.inputs = {"pong": Input(PONG, Pose, kind="fifo")}
        self.outputs = {"count": Output(keys.data_key("blue", 1, "counter", "count"), Pose)}
        self.trigger = OnTick("pong")
        self.seen = 0

    def step(self, tick, inputs):
        self.seen += len(inputs["pong"])
        return {"count": Pose(tick=tick, x_m=float(self.seen), y_m=0.0, theta_rad=0.0)}


def test_roles_of_one_process_hand_each_other_every_message_once_and_still_publish_it(hub):
    from cross.config import SessionConfig
    from cross.session import open_session
    from cross_roles import Echo

    endpoint, session = hub
    _, pongs = _collect(session, PONG, Pose)
    _, counts = _collect(session, keys.data_key("blue", 1, "counter", "count"), Pose)
    ctx = RoleContext(team="blue", robot=1, params={"kind": "fifo"})
    shutdown = Shutdown()
    with open_session(SessionConfig(mode="peer", listen=[], connect=[endpoint])) as shared:
        thread = threading.Thread(target=run_roles, args=(shared, [(ctx, Echo(ctx)), (ctx, _Counter())], shutdown))
        thread.start()
        try:
            assert wait_for(lambda: alive(session, keys.liveliness_key("blue", 1, "counter")), 5)
            pub = session.declare_publisher(PING, encoding=codec.encoding_of(Pose))
            for tick in range(5):
                pub.put(codec.encode(Pose(tick=tick, x_m=0.0, y_m=0.0, theta_rad=0.0)))
                assert counts.get(timeout=5).x_m == tick + 1  # the echo's pong reached the counter once
            # and it went out on zenoh too (later than the hand-over: the counter may be ahead)
            assert [pongs.get(timeout=5).tick for _ in range(5)] == list(range(5))
            assert _drain(pongs) == []
            assert not wait_for(lambda: not counts.empty(), 0.3)
        finally:
            shutdown.request()
            thread.join(5)
