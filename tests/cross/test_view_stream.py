"""The view stream (``cross/sim/view``): its rate cap, that it costs nothing unless watched,
that a snapshot holds what the viewer's own subscriptions gave, and that the viewer takes it,
falls back to every message without it, and adds the robots' keys when it carries no robot."""

from __future__ import annotations

import json
import signal
import sys
import threading
import time

import pytest
import zenoh
from hypothesis import example, given
from hypothesis import strategies as st

from cross import keys
from cross.bus import Bus
from cross.codec import Decoder, encode, encoding_text
from cross.config import SessionConfig
from cross.messages import BallState, Intent, Pose, RobotState, Truth, WaitAction
from cross.session import open_session
from cross.view.live import MatchState, Slots, robot_subscriptions, sim_subscriptions
from cross.view.snapshot import VIEW_KEY, ViewState
from cross.view.stream import RateCap, ViewStream
from cross.view.sources import BELIEFS_WAIT_S, UNWATCHED_S
from experiment.launch import launch
from view_harness import ROOT, state_frame_until, viewer, wait_until

PERIOD_S = 0.05


@given(st.lists(st.floats(min_value=0.0, max_value=5.0), min_size=1, max_size=300))
def test_the_rate_cap_lets_no_more_than_one_per_period_in_the_long_run(times):
    cap = RateCap(PERIOD_S)
    passed = [t for t in sorted(times) if cap.ready(t)]
    assert passed, "the first event always passes"
    # n events in a stretch of w seconds: w >= (n - 1.5) periods, i.e. n <= w / period + 1.5
    for i, first in enumerate(passed):
        for j in range(i + 1, len(passed)):
            assert passed[j] - first >= (j - i - 0.5) * PERIOD_S - 1e-9, (i, j, passed[i:j + 1])


@given(st.lists(st.floats(min_value=0.0, max_value=0.45 * PERIOD_S), min_size=2, max_size=200))
def test_the_rate_cap_passes_every_tick_of_a_realtime_match(jitters):
    # positive control: ticks every period, each a little late, all pass (not every other one)
    cap = RateCap(PERIOD_S)
    assert all(cap.ready(k * PERIOD_S + jitter) for k, jitter in enumerate(jitters))


def test_the_rate_cap_lets_a_fast_lockstep_match_through_at_the_rate():
    cap = RateCap(PERIOD_S)
    passed = sum(cap.ready(k * 0.001) for k in range(2000))  # a tick every millisecond for 2 s
    assert 2.0 / PERIOD_S - 1 <= passed <= 2.0 / PERIOD_S + 1.5


_CHUNKS = st.one_of(st.sampled_from(["blue", "red", "sim", "manager", "Blue", "b.l", "", "1", "x" * 65]),
                    st.text(min_size=0, max_size=70))


def _nameable(team: str, robot: str) -> bool:
    try:
        team_ok = keys.team_chunk(team) == team and len(team) <= 64
    except keys.KeyChunkError:
        team_ok = False
    return team_ok and robot.isdigit() and int(robot) <= 10_000


@given(team=_CHUNKS, robot=st.one_of(st.integers(0, 20_000).map(str), _CHUNKS),
       topic=st.sampled_from(["localization/pose", "vision/head"]))
@example(team="blue", robot="1", topic="localization/pose")  # positive control: a robot's pose is kept
@example(team="sim", robot="1", topic="localization/pose")
def test_a_key_the_snapshot_could_not_carry_is_not_kept(team, robot, topic):
    # a stray publisher's key must not spoil the whole snapshot a viewer decodes
    key = f"cross/{team}/{robot}/{topic}"
    state = MatchState()
    kept = state.hear(key, Pose(tick=1, x_m=0.0, y_m=0.0, theta_rad=0.0), 0.0)
    view = Decoder().decode(VIEW_KEY, encode(state.view(0.0)), ViewState)
    assert view is not None, key
    assert kept == (topic == "localization/pose" and _nameable(team, robot)) and len(view.robots) == int(kept), key


def _truth(tick: int) -> Truth:
    return Truth(tick=tick, stamp_ns=time.time_ns(), sim_time_s=tick * 0.05, ball=BallState(x_m=0.01 * tick, y_m=0.0),
                 robots=[RobotState(team="blue", robot=1, x_m=-1.0, y_m=0.5, theta_rad=0.1)])


class _Beat:
    """The bridge's part, in a thread: a truth published every 5 ms and the stream offered."""

    def __init__(self, bus: Bus, stream: ViewStream) -> None:
        self.bus, self.stream, self.tick, self.stop = bus, stream, 0, threading.Event()
        self._truth = bus.publisher(keys.SIM_TRUTH, Truth, lossless=False)
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self.stop.is_set():
            self.tick += 1
            self._truth.put(_truth(self.tick))
            self.stream.offer()
            time.sleep(0.005)

    def __enter__(self) -> _Beat:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        self.thread.join(5)


def test_the_stream_is_kept_encoded_and_sent_only_while_another_session_subscribes(hub):
    endpoint, session = hub
    bus = Bus(session, "lockstep")
    stream = ViewStream(bus)
    heard: list[tuple[float, bytes]] = []
    with _Beat(bus, stream), open_session(SessionConfig(mode="client", listen=[], connect=[endpoint])) as watcher:
        time.sleep(1.0)
        assert (stream.published, stream.tapped, bus.tap, stream.active) == (0, 0, None, False)
        subscriber = watcher.declare_subscriber(VIEW_KEY, lambda s: heard.append((time.monotonic(), s.payload.to_bytes())))
        assert wait_until(lambda: len(heard) >= 5, 10), "positive control: a subscriber gets the stream"
        time.sleep(2.0)
        window = [t for t, _ in heard if t >= heard[0][0] + 0.5]
        rate = (len(window) - 1) / (window[-1] - window[0])
        assert 10 <= rate <= 20.5, f"{len(window)} snapshots over {window[-1] - window[0]:.2f} s"
        view = Decoder().decode(VIEW_KEY, heard[-1][1], ViewState)
        assert view is not None and view.truth is not None and view.tick == view.truth.tick > 0
        subscriber.undeclare()
        assert wait_until(lambda: not stream.active, 10), "the stream stops when nobody subscribes"
        published, count = stream.published, len(heard)
        time.sleep(1.0)
        assert (stream.published, len(heard), bus.tap) == (published, count, None)


def test_roles_of_other_processes_reach_the_stream_and_put_to_it_only_while_it_is_watched(hub):
    # a multi-process launch: the simulator's bus (here: a truth and the stream) and a robot's
    # pose publisher in another session, which puts on zenoh only while someone there listens
    endpoint, session = hub
    bus = Bus(session, "lockstep")
    stream = ViewStream(bus)
    client = SessionConfig(mode="client", listen=[], connect=[endpoint])
    heard: list[bytes] = []
    with _Beat(bus, stream), open_session(client) as robot, open_session(client) as watcher:
        pose = Bus(robot, "lockstep").publisher(keys.data_key("blue", 2, "localization", "pose"), Pose)
        time.sleep(1.0)
        assert not pose.remote, "nobody watches: the robot's pose stays in its process"
        subscriber = watcher.declare_subscriber(VIEW_KEY, lambda s: heard.append(s.payload.to_bytes()))
        assert wait_until(lambda: pose.remote, 10), "positive control: a watched stream listens to the roles"
        pose.put(Pose(tick=7, stamp_ns=time.time_ns(), x_m=1.5, y_m=-0.5, theta_rad=3.0, spread_m=0.1))

        def robot_shown():
            view = heard and Decoder().decode(VIEW_KEY, heard[-1], ViewState)
            return view and [r for r in view.robots if (r.team, r.robot) == ("blue", 2) and r.pose is not None]

        shown = wait_until(robot_shown, 10)
        assert shown and shown[0].pose.x_m == 1.5 and shown[0].pose.tick == 7, shown
        subscriber.undeclare()
        assert wait_until(lambda: not pose.remote, 10), "unwatched again: the roles stop putting"


def _match_messages(ticks: int) -> list[tuple[str, object]]:
    """Every (key, message) a seeded midfield trial's bridge and roles publish, in order, over
    ``ticks`` ticks: the real roles on the in-process bus (tests/processes/role_chain.py)."""
    sys.path.insert(0, str(ROOT / "tests" / "processes"))
    from role_chain import play
    from sim_bridge.scenario import load_scenario
    from sim_bridge.trial import Trial

    published: list[tuple[str, object]] = []

    def listen(bus: Bus) -> None:
        bus.tap = lambda key, message: published.append((key, message))

    with Trial(load_scenario("midfield"), seed=1, trial=0) as trial:
        play(trial, {"blue/1": "qcbr", "blue/2": "qcbr", "red/1": "goalie", "red/2": "defender"}, ticks, listen=listen)
    return published


def _comparable(frame: bytes) -> dict:
    out = json.loads(frame)
    for name in ("sent_ns", "source", "status_age_s"):
        out.pop(name)
    for robot in out["robots"]:
        robot["age_s"] = sorted(robot["age_s"])  # ages differ by the microseconds between the two paths
    return out


@pytest.mark.slow
def test_a_snapshot_holds_what_the_viewers_own_subscriptions_gave():
    messages = _match_messages(120)
    old = Slots(lambda: None)
    matchers = [(zenoh.KeyExpr(key), hand_off == old.hand_off_kept)
                for key, hand_off in sim_subscriptions(old) + robot_subscriptions(old)]
    viewer_old, published_side, viewer_new, new = MatchState(), MatchState(), MatchState(), Slots(lambda: None)
    compared = 0
    for index, (key, message) in enumerate(messages, 1):
        for expr, kept in matchers:
            if expr.intersects(zenoh.KeyExpr(key)):
                old.store(key, encode(message), encoding_text(type(message)), kept=kept)
        published_side.hear(key, message, time.monotonic())
        if index % 97 == 0 or index == len(messages):
            viewer_old.take(old)
            new.store(VIEW_KEY, encode(published_side.view(time.monotonic())), encoding_text(ViewState))
            viewer_new.take(new)
            assert _comparable(viewer_new.frame()) == _comparable(viewer_old.frame()), f"after message {index}"
            compared += 1
    final = json.loads(viewer_new.frame())
    assert compared > 10 and len(final["robots"]) == 4 and final["truth"]["tick"] >= 100
    assert all({"pose", "percepts", "intent"} <= set(r) for r in final["robots"]), final["robots"]
    assert any("retrieved" in r for r in final["robots"]), "positive control: a case explanation came through"
    assert viewer_new.decoder.total_errors == viewer_old.decoder.total_errors == 0


def _complete(frame: dict) -> bool:
    robots = [r for r in frame["robots"] if {"pose", "percepts", "intent"} <= set(r)]
    return bool(frame["truth"]) and len(robots) == 4 and any("retrieved" in r for r in robots)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_watched_lockstep_match_streams_at_20_hz_shows_everything_and_plays_as_frozen(tmp_path):
    heard: list[float] = []
    sets = ["trials=3", "sim.seed=1", f'run.folder="{tmp_path / "runs"}"']
    with launch(ROOT / "compose" / "match.toml", sets, single_process=True, stop_signal=signal.SIGTERM) as match:
        match.session.declare_subscriber(VIEW_KEY, lambda s: heard.append(time.monotonic()))
        with viewer("--listen", "127.0.0.1:0", "--zenoh-connect", match.hub, timeout_s=60) as (proc, url):
            # before the simulator's first snapshot the viewer may read every message for a moment
            frame = state_frame_until(url, lambda f: f["source"] == "stream" and _complete(f), 120)
            assert frame is not None, "the viewer never showed the whole match from the stream"
        finished = match.finish(timeout_s=240)
    # the seeded trial is the frozen one (tests/e2e/data/frozen_launch_trials.jsonl: midfield, qcbr, trial 0)
    assert len(finished.results) == 3 and (finished.results[0]["outcome"], finished.results[0]["t_outcome_s"]) \
        == ("goal", 11.6), finished.results
    # n snapshots over w seconds: n <= 20 w + 1.5 at the publisher (RateCap); the receiver's clock
    # adds the links' jitter to w, at most one snapshot's worth over a match that lasts only 1-4 s
    # of wall time. How many there are follows how fast the machine plays the match, so the lower
    # bound is on the rate: at least half of 20 Hz, the pauses between trials included.
    assert len(heard) > 10, len(heard)
    span = heard[-1] - heard[0]
    assert 10.0 <= (len(heard) - 1) / span and len(heard) <= 20.0 * span + 1.5 + 1, (len(heard), span)


def _feed(bus: Bus, stop: threading.Event, snapshots: threading.Event) -> None:
    """At 20 Hz: a truth, and a deployed robot's pose and intent; with ``snapshots`` set, also a
    stream snapshot that carries the truth and no robot (a simulator that hears no role)."""
    truth = bus.publisher(keys.SIM_TRUTH, Truth, lossless=False)
    pose = bus.publisher(keys.data_key("blue", 1, "localization", "pose"), Pose)
    intent = bus.publisher(keys.data_key("blue", 1, "decision", "intent"), Intent)
    view = bus.publisher(VIEW_KEY, ViewState, lossless=False)
    tick = 0
    while not stop.is_set():
        tick += 1
        truth.put(now := _truth(tick))
        pose.put(Pose(tick=tick, stamp_ns=time.time_ns(), x_m=-1.0, y_m=0.5, theta_rad=0.1, spread_m=0.2))
        intent.put(Intent(tick=tick, stamp_ns=time.time_ns(), strategy="reactive", action=WaitAction()))
        if snapshots.is_set():
            view.put(ViewState(tick=tick, stamp_ns=time.time_ns(), truth=now))
        time.sleep(0.05)


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_without_a_stream_the_viewer_reads_every_message_and_adds_the_robots_to_a_stream_without_them(hub):
    endpoint, session = hub
    stop, snapshots = threading.Event(), threading.Event()
    feeder = threading.Thread(target=_feed, args=(Bus(session, "realtime"), stop, snapshots), daemon=True)
    with viewer("--listen", "127.0.0.1:0", "--zenoh-connect", endpoint) as (proc, url):
        feeder.start()
        try:
            # the robot is listed from its first message, pose or intent: wait for both
            frame = state_frame_until(url, lambda f: f["truth"] and f["robots"] and "pose" in f["robots"][0], 30)
            assert frame and frame["source"] == "messages", frame
            assert frame["robots"][0]["pose"]["x_m"] == -1.0 and frame["robots"][0]["age_s"]["pose"] < 0.5
            snapshots.set()
            frame = state_frame_until(url, lambda f: f["source"] != "messages", 20)
            assert frame and frame["source"] == "stream" and frame["truth"], frame
            frame = state_frame_until(url, lambda f: f["robots"][0]["age_s"]["pose"] > 1.0, BELIEFS_WAIT_S)
            assert frame and frame["source"] == "stream", "positive control: on the stream alone, the robot is not read"
            frame = state_frame_until(url, lambda f: f["robots"][0]["age_s"]["pose"] < 0.5, BELIEFS_WAIT_S + 10)
            assert frame and frame["source"] == "stream+messages" and frame["truth"], "the robot's own messages, fresh"
            snapshots.clear()
            frame = state_frame_until(url, lambda f: f["source"] == "messages", 20)
            assert frame and frame["truth"] and frame["robots"], "a stream that stops: every message again"
        finally:
            stop.set()
            feeder.join(5)
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
        err = proc.stderr.read()
    assert [line for line in err.splitlines() if line.startswith("view: source")] == [
        "view: source messages", "view: source stream", "view: source stream+messages", "view: source messages"], err


@pytest.mark.slow
@pytest.mark.timeout(120)
def test_a_viewer_without_a_page_subscribes_to_nothing_and_a_page_brings_the_stream_back(hub):
    endpoint, session = hub
    bus = Bus(session, "lockstep")
    stream = ViewStream(bus)
    with _Beat(bus, stream), viewer("--listen", "127.0.0.1:0", "--zenoh-connect", endpoint) as (proc, url):
        assert wait_until(lambda: stream.active, 10), "positive control: a new viewer subscribes to the stream"
        began = time.monotonic()
        assert wait_until(lambda: not stream.active, UNWATCHED_S + 10), "no page: the viewer stops subscribing"
        assert time.monotonic() - began >= UNWATCHED_S - 2.0, "the stream was dropped before the grace ran out"
        frame = state_frame_until(url, lambda f: f["source"] == "stream" and f["truth"], 20)
        assert frame and stream.active and frame["truth"]["tick"] > 0, frame
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
        err = proc.stderr.read()
    sources = [line for line in err.splitlines() if line.startswith("view: source")]
    assert sources == ["view: source stream", "view: source none", "view: source stream"], err
