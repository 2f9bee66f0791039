"""``cross bench transport``: round trips between two processes over loopback, typed against raw.

Both measurements run in the same invocation with the same pattern, so their ratio is the cost
of the runtime: this process publishes a ping and waits for the answer; a subprocess answers it.

- **raw**: the answer is the ping's bytes, put back by the subprocess's main thread after a zenoh
  callback handed the sample over;
- **typed**: the ping is an encoded :class:`Pose`, the subprocess runs the node shell with an
  echo role (hand-off, decode, step, encode, publish), and this side decodes the answer.

Prints ``{"typed_rtt_us": {"p50", "p99"}, "raw_rtt_us": {...}, "typed_over_raw_p50": ...,
"typed_over_raw_p99": ..., "round_trips": ..., "rss_mb": ...}``, where ``rss_mb`` is the resident size of the node-shell subprocess.
"""

from __future__ import annotations

import argparse
import queue
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

from cross import keys
from cross.codec import Decoder, encode, encoding_of
from cross.config import SessionConfig
from cross.messages import Pose
from cross.node import Input, OnTick, Output, RoleContext, run_roles
from cross.session import open_session
from cross.shutdown import Shutdown

PING = keys.data_key("bench", 1, "pinger", "ping")
PONG = keys.data_key("bench", 1, "echo", "pong")
READY = keys.liveliness_key("bench", 1, "echo")
WARMUP = 200
_REPLY_TIMEOUT_S = 5.0


class _Echo:
    """Answers each Pose on the ping key with the same Pose."""

    name = "echo"

    def __init__(self) -> None:
        self.inputs = {"ping": Input(PING, Pose)}
        self.outputs = {"pong": Output(PONG, Pose)}
        self.trigger = OnTick("ping")

    def step(self, tick, inputs):
        ping = inputs["ping"]
        return {"pong": Pose(tick=ping.tick, stamp_ns=ping.stamp_ns, x_m=ping.x_m, y_m=ping.y_m, theta_rad=ping.theta_rad)}


def _pong(kind: str, listen: str) -> None:
    """The answering side (runs in the subprocess) until SIGTERM."""
    shutdown = Shutdown().install()
    with open_session(SessionConfig(listen=[listen], connect=[])) as session:
        if kind == "typed":
            run_roles(session, [(RoleContext(team="bench", robot=1), _Echo())], shutdown)
            return
        inbox: queue.SimpleQueue = queue.SimpleQueue()
        pub = session.declare_publisher(PONG, express=True)
        sub = session.declare_subscriber(PING, inbox.put)
        token = session.liveliness().declare_token(READY)
        while not shutdown:
            try:
                sample = inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            pub.put(sample.payload.to_bytes())
        token.undeclare()
        sub.undeclare()


def _free_endpoint() -> str:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{sock.getsockname()[1]}"


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _percentiles(samples_us: list[float]) -> dict[str, float]:
    cuts = statistics.quantiles(samples_us, n=100, method="inclusive")
    return {"p50": round(statistics.median(samples_us), 1), "p99": round(cuts[98], 1)}


def _measure(kind: str, round_trips: int) -> tuple[list[float], float]:
    """Round-trip times (µs) against a fresh ``kind`` subprocess, and its resident size (MB)."""
    listen = _free_endpoint()
    pong = subprocess.Popen(
        [sys.executable, "-m", "cross.bench", "--pong", kind, "--listen", listen], start_new_session=True
    )
    try:
        with open_session(SessionConfig(listen=[], connect=[listen])) as session:
            inbox: queue.SimpleQueue = queue.SimpleQueue()
            sub = session.declare_subscriber(PONG, inbox.put)
            deadline = time.monotonic() + 30
            while not any(r.ok for r in session.liveliness().get(READY, timeout=1.0)):
                if time.monotonic() > deadline or pong.poll() is not None:
                    raise RuntimeError(f"the {kind} answering process did not come up")
                time.sleep(0.05)
            pub = session.declare_publisher(PING, encoding=encoding_of(Pose) if kind == "typed" else None, express=True)
            decoder = Decoder()
            payload = encode(Pose(tick=0, x_m=1.0, y_m=2.0, theta_rad=0.5))
            times: list[float] = []
            for i in range(WARMUP + round_trips):
                start = time.perf_counter_ns()
                if kind == "typed":
                    pub.put(encode(Pose(tick=i, stamp_ns=time.time_ns(), x_m=1.0, y_m=2.0, theta_rad=0.5)))
                    reply = inbox.get(timeout=_REPLY_TIMEOUT_S)
                    answer = decoder.decode(PONG, reply.payload.to_bytes(), Pose, str(reply.encoding))
                    if answer is None or answer.tick != i:
                        raise RuntimeError(f"typed round trip {i} came back as {answer!r}")
                else:
                    pub.put(payload)
                    inbox.get(timeout=_REPLY_TIMEOUT_S).payload.to_bytes()
                if i >= WARMUP:
                    times.append((time.perf_counter_ns() - start) / 1000.0)
            rss = _rss_mb(pong.pid)
            sub.undeclare()
    finally:
        pong.terminate()
        pong.wait(10)
    return times, rss


def transport(round_trips: int = 2000) -> dict[str, object]:
    """Typed and raw round-trip percentiles measured in this run, their ratio, and the RSS of a
    process running a node shell and its session."""
    raw, _ = _measure("raw", round_trips)
    typed, rss = _measure("typed", round_trips)
    typed_pct, raw_pct = _percentiles(typed), _percentiles(raw)
    return {
        "typed_rtt_us": typed_pct,
        "raw_rtt_us": raw_pct,
        "typed_over_raw_p50": round(typed_pct["p50"] / raw_pct["p50"], 2),
        "typed_over_raw_p99": round(typed_pct["p99"] / raw_pct["p99"], 2),
        "round_trips": round_trips,
        "rss_mb": round(rss, 1),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="The answering side of cross bench transport.")
    parser.add_argument("--pong", choices=["raw", "typed"], required=True)
    parser.add_argument("--listen", required=True)
    args = parser.parse_args()
    _pong(args.pong, args.listen)
