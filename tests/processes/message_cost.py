"""What one message costs the process that receives it and answers, over zenoh on loopback: the
floor under a multi-process launch, where every role is a process and each tick is about a
hundred such messages (docs/performance.md, "Where a multi-process tick goes").

    .venv/bin/python tests/processes/message_cost.py [--messages 2000] [--rounds 3]

This process pings an echo subprocess one message at a time (the next after the answer, as the
lockstep chain goes) and the echo answers each from its main thread, as a role publishes. The
echo runs zenoh as a launch's children do (``cross.config.COMPACT_RUNTIME``) and takes each
sample in one of three ways:

- ``thread``: a plain Python callback, which zenoh-python runs on a Python thread of its own
  that hands the sample to the main thread through a queue: what :class:`cross.bus.Bus` does;
- ``direct``: the same callback run on zenoh's own thread (``Callback(..., indirect=False)``);
- ``channel``: a zenoh FIFO channel that the main thread blocks on, without a callback.

Each round starts a fresh echo per way, in turn. The echo measures its own CPU time
(``getrusage``, user and system) over the messages after a warm-up. Prints JSON: per way, the
median over the rounds of the echo's microseconds of CPU per message (``user``, ``sys``,
``total``, and each round's total) and the median round trip.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from cross.config import COMPACT_RUNTIME, SessionConfig, free_port  # noqa: E402
from cross.session import open_session  # noqa: E402

WAYS = ("thread", "direct", "channel")
PING, PONG = "bench/message_cost/ping", "bench/message_cost/pong"
PAYLOAD = bytes(200)  # about a percepts message
WARMUP = 100
_ANSWER_TIMEOUT_S = 5.0


def echo(way: str, endpoint: str, messages: int) -> None:
    """Answer ``messages`` pings, then print this process's CPU per answered message as JSON."""
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    with open_session(SessionConfig(listen=[endpoint], connect=[])) as session:
        if way == "channel":
            subscriber = session.declare_subscriber(PING, zenoh.handlers.FifoChannel(64))
            take = subscriber.handler.recv
        else:
            handler = inbox.put if way == "thread" else zenoh.handlers.Callback(inbox.put, indirect=False)
            subscriber = session.declare_subscriber(PING, handler)
            take = inbox.get
        answer = session.declare_publisher(PONG, express=True)
        print("ready", flush=True)
        for _ in range(WARMUP):
            answer.put(take().payload.to_bytes())
        before = resource.getrusage(resource.RUSAGE_SELF)
        for _ in range(messages):
            answer.put(take().payload.to_bytes())
        after = resource.getrusage(resource.RUSAGE_SELF)
        subscriber.undeclare()
    print(json.dumps({"user": (after.ru_utime - before.ru_utime) / messages * 1e6,
                      "sys": (after.ru_stime - before.ru_stime) / messages * 1e6}), flush=True)


def one_way(way: str, messages: int) -> dict:
    """One echo of ``way``, pinged ``messages`` times after the warm-up: its CPU per message and
    the median round trip."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "ZENOH_RUNTIME": COMPACT_RUNTIME}
    # started before this process opens a session: nothing forks after one exists
    proc = subprocess.Popen([sys.executable, __file__, "--echo", way, endpoint, str(messages)],
                            stdout=subprocess.PIPE, text=True, env=env)
    try:
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"echo {way} did not start")
        answers: queue.SimpleQueue = queue.SimpleQueue()
        trips = []
        with open_session(SessionConfig(listen=[], connect=[endpoint])) as session:
            pong = session.declare_subscriber(PONG, answers.put)
            ping = session.declare_publisher(PING, express=True)
            time.sleep(0.3)  # the subscriptions reach each other
            for i in range(WARMUP + messages):
                sent = time.perf_counter()
                ping.put(PAYLOAD)
                answers.get(timeout=_ANSWER_TIMEOUT_S)
                if i >= WARMUP:
                    trips.append((time.perf_counter() - sent) * 1e6)
            pong.undeclare()
        cpu = json.loads(proc.stdout.readline())
    finally:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # an echo left waiting for pings that never came
            proc.kill()
            proc.wait()
    return {**cpu, "rtt_us": statistics.median(trips)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--messages", type=int, default=2000, help="messages timed per echo (default 2000)")
    parser.add_argument("--rounds", type=int, default=3, help="echoes of each way, in turn (default 3)")
    parser.add_argument("--echo", nargs=3, metavar=("WAY", "ENDPOINT", "MESSAGES"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        way, endpoint, messages = args.echo
        echo(way, endpoint, int(messages))
        return
    if args.messages < 1 or args.rounds < 1:
        parser.error("--messages and --rounds must be at least 1")
    runs: dict[str, list[dict]] = {way: [] for way in WAYS}
    for round_ in range(args.rounds):
        for way in WAYS:
            runs[way].append(one_way(way, args.messages))
            print(f"round {round_ + 1}/{args.rounds} {way} done", file=sys.stderr, flush=True)
    print(json.dumps({"messages": args.messages, "rounds": args.rounds, "us_per_message": {
        way: {"user": round(statistics.median(r["user"] for r in got), 1),
              "sys": round(statistics.median(r["sys"] for r in got), 1),
              "total": round(statistics.median(r["user"] + r["sys"] for r in got), 1),
              "rounds_total": [round(r["user"] + r["sys"], 1) for r in got],
              "rtt_us": round(statistics.median(r["rtt_us"] for r in got), 1)}
        for way, got in runs.items()}, "load_average": [round(x, 2) for x in os.getloadavg()]}))


if __name__ == "__main__":
    main()
