"""The viewer is read-only and minds the team network's security: real zenoh sessions on
loopback, the viewer in its own process, a real seeded launch and a real secure launch."""

from __future__ import annotations

import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import pytest

from cross import security
from cross.config import SessionConfig, free_port
from cross.session import open_session
from cross.view.live import Slots, subscriptions
from experiment.launch import launch
from view_harness import ROOT, env, state_frame_until, viewer, wait_until

ECHOES = ROOT / "tests" / "cross" / "data" / "echoes.toml"


def _relay(inbox: queue.SimpleQueue, session, relayed: set, stop: threading.Event) -> None:
    """Put every sample of ``inbox`` again on ``session`` (a thread: zenoh's callbacks only queue)."""
    while not stop.is_set():
        try:
            sample = inbox.get(timeout=0.1)
        except queue.Empty:
            continue
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        relayed.add((key, payload))
        session.put(key, payload, encoding=sample.encoding)


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_the_viewer_puts_nothing_on_the_network_it_watches(tmp_path):
    # A seeded launch, relayed by the test into a router the test owns, which is the viewer's only
    # link: whatever reaches the router's subscriber on cross/** is either the launch's, as the
    # test relayed it, or the viewer's own.
    hub = f"tcp/127.0.0.1:{free_port()}"
    heard: deque[tuple[str, bytes]] = deque()
    relayed: set[tuple[str, bytes]] = set()
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    stop = threading.Event()
    # trial after trial until the test stops it, so that the stream outlasts a slow viewer's start
    sets = ["trials=0", "sim.seed=1", "run.mode=realtime", f'run.folder="{tmp_path / "runs"}"']
    with launch(ROOT / "compose" / "match.toml", sets, single_process=True, stop_signal=signal.SIGTERM) as match, \
            open_session(SessionConfig(mode="router", listen=[hub], connect=[])) as router, \
            open_session(SessionConfig(mode="client", listen=[], connect=[hub])) as relay:
        router.declare_subscriber("cross/**", lambda s: heard.append((str(s.key_expr), s.payload.to_bytes())))
        for key, _ in subscriptions(Slots(lambda: None)):
            match.session.declare_subscriber(key, inbox.put)
        relaying = threading.Thread(target=_relay, args=(inbox, relay, relayed, stop), daemon=True)
        relaying.start()
        try:
            with viewer("--listen", "127.0.0.1:0", "--zenoh-connect", hub) as (_, url):
                seen = state_frame_until(url, lambda f: f["truth"] and len([r for r in f["robots"] if "pose" in r]) == 4
                                     and f["source"] == "stream", 90)
                assert seen, "the viewer never showed the launch's truth and four robots' poses from the view stream"
                state_frame_until(url, lambda f: False, 3.0)  # a page connected for 3 s more: frames pushed, status polled
        finally:
            stop.set()
            relaying.join(5)
        time.sleep(0.5)  # the last relayed samples on their way to the router
    assert len(relayed) > 100 and len(set(heard) & relayed) >= 0.9 * len(relayed), \
        f"positive control: the router heard {len(set(heard) & relayed)} of the launch's {len(relayed)} relayed samples"
    foreign = [(key, len(payload)) for key, payload in heard if (key, payload) not in relayed]
    assert not foreign, f"samples from the viewer's session: {foreign[:5]}"


def _secure_launch(tmp_path: Path, creds: Path, hub: str) -> subprocess.Popen:
    child_env = env()
    child_env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests" / "cross"), child_env["PYTHONPATH"]])
    return subprocess.Popen(
        [sys.executable, "-m", "cross.cli", "launch", str(ECHOES), "--set", f'zenoh.credentials="{creds}"',
         "--set", f'zenoh.listen=["{hub}"]', "--set", f'run.folder="{tmp_path / "runs"}"'],
        env=child_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _listening(endpoint: str) -> bool:
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    with socket.socket() as probe:
        return probe.connect_ex((host, int(port))) == 0


@pytest.mark.slow
def test_in_a_secure_launch_the_observers_credential_shows_the_processes_and_a_teams_does_not(tmp_path):
    creds = tmp_path / "creds"
    security.make_credentials(creds, ["blue", "red"])
    hub = f"tcp/127.0.0.1:{free_port()}"
    proc = _secure_launch(tmp_path, creds, hub)

    def processes(frame) -> int:
        return sum(len(s["processes"]) for s in frame["status"])

    try:
        assert wait_until(lambda: _listening(hub), 60), "the secure launch's hub never listened"
        observer = str(security.credential_path(creds, "observer"))
        with viewer("--listen", "127.0.0.1:0", "--zenoh-connect", hub, "--zenoh-credentials", observer,
                    timeout_s=60) as (_, url):
            seen = state_frame_until(url, lambda f: processes(f) == 3, 60)
            assert seen, "the observer's view never listed the launch's three processes"
            assert {p["state"] for s in seen["status"] for p in s["processes"]} <= {"starting", "running"}
        blue = str(security.credential_path(creds, "blue"))
        with viewer("--listen", "127.0.0.1:0", "--zenoh-connect", hub, "--zenoh-credentials", blue) as (_, url):
            # a frame comes once a status query has been answered, or not (status_age_s set)
            seen = state_frame_until(url, lambda f: f["status_age_s"] is not None, 20)
            assert seen is not None and processes(seen) == 0, "a team's credential read the managers' status"
        done = subprocess.run([sys.executable, "-m", "cross.cli", "view", "--listen", "127.0.0.1:0",
                               "--zenoh-connect", hub], env=env(), capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and done.stderr.startswith("error: cannot connect"), done.stderr
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
