"""The node shell on real sessions: a role in another process, synchronised inputs, garbage."""

from __future__ import annotations

import queue
import signal
import threading
import time

import msgspec

from cross import codec, keys
from cross.bus import Bus
from cross.messages import Heartbeat, Imu, Odometry, Pose, Referee, TeamState
from cross.node import run_roles
from cross.role import Input, OnTick, Output, Role, RoleContext
from cross.shutdown import Shutdown
from cross_harness import alive, role_command, wait_for
from cross_roles import PingInputs, PongOutputs, echo, teammates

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


def _run_in_thread(hub, roles, mode="lockstep"):
    """Run ``roles`` on a session of their own (the bus hands this process's own messages over
    itself, so a role and the test's session must be two sessions), in a thread."""
    shutdown = Shutdown()

    def run():
        with open_own_session(hub) as own:
            run_roles(Bus(own, mode), roles, shutdown)

    thread = threading.Thread(target=run)
    thread.start()
    return shutdown, thread


def _teammates_in_thread(hub, deadline_s):
    ctx = RoleContext(team="blue", robot=1, params={"mates": [2, 3], "deadline_s": deadline_s})
    return _run_in_thread(hub, [(ctx, teammates(ctx))])


def test_a_synchronised_input_uses_exactly_the_lagged_tick_of_each_publisher(hub):
    _, session = hub
    sub, sums = _collect(session, keys.data_key("blue", 1, "teammates", "sum"), Pose)
    shutdown, thread = _teammates_in_thread(hub, deadline_s=10.0)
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
    shutdown, thread = _teammates_in_thread(hub, deadline_s=0.2)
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


class _NoOutputs(msgspec.Struct):
    pong: Pose | None = None


def _slow(ticks: list[int]) -> Role:
    """Echo that takes 0.3 s over its first step, so a burst piles up behind it."""

    def step(inputs: PingInputs) -> _NoOutputs:
        if not ticks:
            time.sleep(0.3)
        ticks.append(inputs.tick)
        return _NoOutputs()

    return Role(name="slow", step=step, reads=PingInputs, trigger=OnTick("ping"), inputs={"ping": Input(PING, Pose)},
                outputs={"pong": Output(keys.data_key("blue", 1, "slow", "pong"), Pose)})


def _burst_behind_a_slow_step(hub, mode):
    session = hub[1]
    ticks: list[int] = []
    ctx = RoleContext(team="blue", robot=1, mode=mode)
    shutdown, thread = _run_in_thread(hub, [(ctx, _slow(ticks))], mode)
    try:
        assert wait_for(lambda: alive(session, keys.liveliness_key("blue", 1, "slow")), 5)
        for tick in range(20):
            session.put(PING, codec.encode(Pose(tick=tick, x_m=0.0, y_m=0.0, theta_rad=0.0)))
        assert wait_for(lambda: ticks and ticks[-1] == 19, 5)
    finally:
        shutdown.request()
        thread.join(5)
    return ticks


def test_in_lockstep_every_tick_of_the_trigger_gets_its_step_in_order(hub):
    assert _burst_behind_a_slow_step(hub, "lockstep") == list(range(20))


def test_in_realtime_a_late_role_steps_on_the_newest_tick(hub):
    ticks = _burst_behind_a_slow_step(hub, "realtime")
    assert ticks[-1] == 19 and len(ticks) < 20


class _PongsInputs(msgspec.Struct):
    tick: int
    pong: list[Pose]


class _CountOutputs(msgspec.Struct):
    count: Pose


def _counter() -> Role:
    """Counts every Pose on ``cross/blue/1/echo/pong`` (a FIFO input) and answers with the count."""
    seen = [0]

    def step(inputs: _PongsInputs) -> _CountOutputs:
        seen[0] += len(inputs.pong)
        return _CountOutputs(Pose(tick=inputs.tick, x_m=float(seen[0]), y_m=0.0, theta_rad=0.0))

    return Role(name="counter", step=step, reads=_PongsInputs, trigger=OnTick("pong"),
                inputs={"pong": Input(PONG, Pose, kind="fifo")},
                outputs={"count": Output(keys.data_key("blue", 1, "counter", "count"), Pose)})


def test_roles_of_one_process_hand_each_other_every_message_once_and_still_publish_it(hub):
    from cross.config import SessionConfig
    from cross.session import open_session

    endpoint, session = hub
    _, pongs = _collect(session, PONG, Pose)
    _, counts = _collect(session, keys.data_key("blue", 1, "counter", "count"), Pose)
    ctx = RoleContext(team="blue", robot=1, params={"kind": "fifo"})
    shutdown = Shutdown()
    with open_session(SessionConfig(mode="peer", listen=[], connect=[endpoint])) as shared:
        thread = threading.Thread(target=run_roles, args=(Bus(shared), [(ctx, echo(ctx)), (ctx, _counter())], shutdown))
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


class _RefereeInputs(msgspec.Struct):
    tick: int
    ping: Pose


def _recording_role(steps: list[int], resets: list[tuple[int, int] | None]) -> Role:
    """Echo that records the ticks it stepped and the trials it was reset for."""

    def step(inputs: _RefereeInputs) -> PongOutputs:
        steps.append(inputs.tick)
        return PongOutputs(Pose(x_m=float(inputs.tick), y_m=0.0, theta_rad=0.0))

    def reset(referee):
        resets.append(None if referee is None else (referee.seed, referee.trial))

    return Role(name="echo", step=step, reads=_RefereeInputs, trigger=OnTick("ping"), reset=reset,
                inputs={"ping": Input(PING, Pose)}, outputs={"pong": Output(PONG, Pose)})


def _in_process(role: Role):
    """A role on a bus without a session, with a subscriber of its pongs and a way to feed it."""
    from cross.codec import Decoder
    from cross.messages import Referee
    from cross.node import NodeLoop

    bus = Bus(None)
    loop = NodeLoop(bus, [(RoleContext(team="blue", robot=1), role)])
    pongs: list[Pose] = []
    bus.subscribe(PONG, Pose, lambda key, msg, now: pongs.append(msg), Decoder())
    ping, referee = bus.publisher(PING, Pose), bus.publisher(keys.SIM_REFEREE, Referee)

    def tick(t: int, trial: int = 0) -> None:
        referee.put(Referee(tick=t, state="playing", seed=1, trial=trial))
        ping.put(Pose(tick=t, x_m=0.0, y_m=0.0, theta_rad=0.0))
        for _ in range(3):
            loop.turn(time.monotonic())

    return tick, pongs


def test_the_shell_steps_a_tick_once_and_answers_it_again_with_the_same_outputs():
    steps, resets = [], []
    tick, pongs = _in_process(_recording_role(steps, resets))
    from cross.node_inputs import DUPLICATE_GAP_S

    tick(0)
    time.sleep(DUPLICATE_GAP_S)
    tick(0)  # the simulator re-publishes its first tick at start-up (every 0.25 s)
    tick(1)
    assert steps == [0, 1]
    assert [p.tick for p in pongs] == [0, 0, 1] and pongs[1] is pongs[0]


def test_the_shell_resets_a_role_when_the_trial_changes_or_ticks_go_back():
    steps, resets = [], []
    tick, _ = _in_process(_recording_role(steps, resets))
    for t in range(3):
        tick(t, trial=0)
    assert resets == [(1, 0)]  # the first trial starts the role afresh, once
    tick(3, trial=1)
    tick(4, trial=1)
    assert resets == [(1, 0), (1, 1)]
    tick(0, trial=1)  # the simulator restarted without a progress file
    assert resets == [(1, 0), (1, 1), (1, 1)] and steps == [0, 1, 2, 3, 4, 0]


def test_the_bus_puts_a_message_on_zenoh_only_while_another_session_subscribes(hub):
    from cross.codec import Decoder

    _, session = hub
    local: list[Pose] = []
    with open_own_session(hub) as own:
        bus = Bus(own)
        bus.subscribe(PONG, Pose, lambda key, msg, now: local.append(msg), Decoder())
        pong = bus.publisher(PONG, Pose)
        sent = Pose(tick=1, x_m=1.0, y_m=0.0, theta_rad=0.0)
        pong.put(sent)
        bus.wait(time.monotonic() + 1.0)
        assert local == [sent] and local[0] is sent  # handed over as the Struct itself
        assert not pong.remote  # nobody else listens: nothing was encoded or put
        _, remote = _collect(session, PONG, Pose)
        assert wait_for(lambda: pong.remote, 5), "zenoh never reported the other session's subscriber"
        pong.put(Pose(tick=2, x_m=2.0, y_m=0.0, theta_rad=0.0))
        assert remote.get(timeout=5).tick == 2


def open_own_session(hub):
    from cross.config import SessionConfig
    from cross.session import open_session

    return open_session(SessionConfig(mode="peer", listen=[], connect=[hub[0]]))


class _PingImuReferee(msgspec.Struct):
    tick: int
    ping: Pose
    imu: Imu | None
    referee: Referee | None


def _echo_hearing_the_simulator(ctx: RoleContext) -> Role:
    """The echo role reading the simulator's IMU and referee too, as every role reads some
    simulator sensor: the shell's clock follows those."""
    role = echo(ctx)
    return Role(name=role.name, step=lambda inputs: role.step(inputs), reads=_PingImuReferee, trigger=role.trigger,
                inputs={**role.inputs, "imu": Input(keys.sim_key(ctx.team, ctx.robot, "imu"), Imu),
                        "referee": Input(keys.SIM_REFEREE, Referee)},
                outputs=role.outputs)


def _clocked_echo():
    """A shell stepping that role on an in-process bus; what it answered; and a way to send
    a ping of some tick, the simulator's IMU and its referee."""
    from cross.codec import Decoder
    from cross.node import NodeLoop

    bus = Bus(None)
    ctx = RoleContext(team="blue", robot=1)
    loop = NodeLoop(bus, [(ctx, _echo_hearing_the_simulator(ctx))])
    pongs: list[Pose] = []
    bus.subscribe(PONG, Pose, lambda key, msg, now: pongs.append(msg), Decoder())
    ping, imu, referee = (bus.publisher(PING, Pose), bus.publisher(keys.sim_key("blue", 1, "imu"), Imu),
                          bus.publisher(keys.SIM_REFEREE, Referee))

    def send(tick: int, what: str = "ping", x: float = 0.0) -> None:
        if what == "ping":
            ping.put(Pose(tick=tick, x_m=x, y_m=0.0, theta_rad=0.0))
        elif what == "imu":
            imu.put(Imu(tick=tick, yaw_rad=0.0, gyro_z_rps=0.0))
        else:
            referee.put(Referee(tick=tick, state="playing"))
        for _ in range(3):
            loop.turn(time.monotonic())

    return loop, pongs, send


def test_a_message_ticks_beyond_the_simulator_s_clock_is_refused_and_counted():
    from cross.node_inputs import FUTURE_TICKS

    loop, pongs, send = _clocked_echo()
    send(10**9)  # before the simulator's first tick (a real robot has none): no bound
    send(5, "referee")  # a simulator's first referee: its count begins, an older tick is let in
    send(5, "imu")
    send(5 + FUTURE_TICKS)  # positive control: within the margin
    send(6 + FUTURE_TICKS)  # forged: past it
    assert [p.tick for p in pongs] == [10**9, 5 + FUTURE_TICKS]
    assert loop.nodes[0].refused == 1


def test_a_process_started_mid_trial_takes_in_the_ticks_after_an_old_referee_in_force():
    """A role restarted mid-trial in lockstep hears first the referee in force, published again
    when it joins, whose tick is that of the trial's start: the clock is the sensors' tick, not
    that one, else every sensor since is refused as future and the role never steps again."""
    from cross.node_inputs import FUTURE_TICKS

    loop, pongs, send = _clocked_echo()
    send(352, "referee")  # in force since tick 352
    send(500, "imu")  # positive control of the bound below: the clock is at 500
    send(500)
    send(501 + FUTURE_TICKS)
    assert [p.tick for p in pongs] == [500] and loop.nodes[0].refused == 1
    send(3, "referee")  # a new simulator: its tick is unknown until its sensors say
    send(4, "imu")
    send(4 + FUTURE_TICKS)
    send(5 + FUTURE_TICKS)
    assert [p.tick for p in pongs] == [500, 4 + FUTURE_TICKS] and loop.nodes[0].refused == 2


def test_old_ticks_are_refused_until_the_simulator_s_ticks_go_back_and_a_repeated_tick_steps_at_most_every_gap():
    """A flood of old or repeated ticks (issue: 20,000 camera messages stalled lockstep, reset
    roles and changed a trial): an old tick is refused and counted unless the simulator's ticks
    went back since (a new bridge replays from its first tick), and the same tick again causes a
    step at most every DUPLICATE_GAP_S (the simulator repeats its first tick at start-up)."""
    from cross.node_inputs import DUPLICATE_GAP_S

    loop, pongs, send = _clocked_echo()
    send(20, "referee")
    send(20, "imu")
    send(20)
    send(19, x=9.0)  # an old tick: refused
    for _ in range(50):  # a burst of the same tick: no step
        send(20, x=9.0)
    assert [p.tick for p in pongs] == [20] and loop.nodes[0].refused == 51
    time.sleep(DUPLICATE_GAP_S)
    send(20)  # the same tick after the gap: a step, answered with the outputs of tick 20
    assert [(p.tick, p.x_m) for p in pongs] == [(20, 0.0), (20, 0.0)]
    send(3, "referee")  # a new bridge counts from its first tick
    send(3, x=1.0)
    assert [(p.tick, p.x_m) for p in pongs][-1] == (3, 1.0) and loop.nodes[0].refused == 51


def test_after_a_silence_the_simulator_s_ticks_move_the_clock_on():
    """A process that heard nothing of the simulator for a while (a cut link, a stopped process)
    takes in its ticks since: the clock bounds other ticks only while the simulator is heard,
    else its sensors, the clock's only source, would be refused for good."""
    from cross.node_inputs import FUTURE_TICKS, SILENT_S

    loop, pongs, send = _clocked_echo()
    send(200, "imu")
    send(300, "imu")  # the positive control: past the bound while the simulator is heard, refused
    send(200 + FUTURE_TICKS)
    time.sleep(SILENT_S)
    send(400, "imu")  # the link back
    send(400)
    assert [p.tick for p in pongs] == [200 + FUTURE_TICKS, 400] and loop.nodes[0].refused == 1


class _PingImuHint(msgspec.Struct):
    tick: int
    ping: Pose
    imu: Imu | None
    hint: Pose | None


def test_a_node_is_polled_on_its_trigger_or_while_its_step_waits_not_on_every_input(monkeypatch):
    import cross.node
    from cross.codec import Decoder
    from cross.node import NodeLoop
    from cross.role import same_tick

    monkeypatch.setattr(cross.node, "IDLE_WAKE_S", 60.0)  # no poll by the clock while the test runs
    ctx = RoleContext(team="blue", robot=1)
    role = echo(ctx)
    hint_key = keys.data_key("blue", 1, "echo", "hint")
    waiting = Role(name=role.name, step=lambda inputs: role.step(inputs), reads=_PingImuHint, trigger=role.trigger,
                   inputs={**role.inputs, "imu": same_tick(keys.sim_key("blue", 1, "imu"), Imu, deadline_s=30.0),
                           "hint": Input(hint_key, Pose)},
                   outputs=role.outputs)
    bus = Bus(None)
    loop = NodeLoop(bus, [(ctx, waiting)])
    node = loop.nodes[0]
    polls: list[float] = []
    poll = node.poll
    monkeypatch.setattr(node, "poll", lambda now: polls.append(now) or poll(now))
    pongs: list[Pose] = []
    bus.subscribe(PONG, Pose, lambda key, msg, now: pongs.append(msg), Decoder())
    ping, imu, hint = bus.publisher(PING, Pose), bus.publisher(keys.sim_key("blue", 1, "imu"), Imu), \
        bus.publisher(hint_key, Pose)

    def turns() -> None:
        for _ in range(3):
            loop.turn(time.monotonic())

    turns()  # the first look, by the clock
    ping.put(Pose(tick=0, x_m=0.0, y_m=0.0, theta_rad=0.0))
    turns()
    assert len(polls) == 2 and pongs == []  # the trigger polled the node; its step waits for the IMU
    imu.put(Imu(tick=0, yaw_rad=0.0, gyro_z_rps=0.0))
    turns()
    assert len(polls) == 3 and [p.tick for p in pongs] == [0]  # the input a step waited for
    inputs = node.inputs
    imu.put(Imu(tick=1, yaw_rad=0.0, gyro_z_rps=0.0))
    hint.put(Pose(tick=1, x_m=0.0, y_m=0.0, theta_rad=0.0))
    turns()
    assert node.inputs == inputs + 2 and len(polls) == 3  # taken in; no step waits, so no poll
    ping.put(Pose(tick=1, x_m=0.0, y_m=0.0, theta_rad=0.0))
    turns()
    assert len(polls) == 4 and [p.tick for p in pongs] == [0, 1]
