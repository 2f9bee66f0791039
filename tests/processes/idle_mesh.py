"""What the links of a multi-process launch cost while no message flows: a router hub and N peer
sessions that join it and, by zenoh's gossip, each other (as a launch's children do, every one
linked to every other), holding still. What they use is zenoh's upkeep alone, above all the
keep-alive an idle link sends four times a lease (docs/performance.md, "The lease of a match on
one machine").

    .venv/bin/python tests/processes/idle_mesh.py [--peers 25] [--hold-s 10] [--rounds 2]
        [--lease-s 1.5 --lease-s 10 ...]

Every session is opened by :func:`cross.session.open_session` in a process of its own, with the
zenoh runtime of a launch's children (``cross.config.COMPACT_RUNTIME``). For each round and each
lease in turn, the sessions start, link, settle for two seconds, and are then measured for
``hold_s``: the CPU (user and system, ``/proc``) of all of them together. Prints JSON: per lease,
the CPU-s per wall second of every round, and the TCP connections the mesh had.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from cross.config import COMPACT_RUNTIME, free_port  # noqa: E402

SETTLE_S = 2.0
# One session: open, say so, hold until stdin closes (the measuring process ends it).
SESSION = """
import sys
from cross.config import SessionConfig
from cross.session import open_session
mode, listen, connect, lease_s = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
cfg = SessionConfig(mode=mode, listen=[listen], connect=[connect] if connect else [], lease_s=lease_s)
with open_session(cfg):
    print("open", flush=True)
    sys.stdin.read()
"""


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _tcp_connections() -> int:
    """The machine's established TCP connections (the mesh's, with nothing else running): both
    ends of each are sockets of this machine."""
    lines = Path("/proc/net/tcp").read_text().splitlines()[1:]
    return sum(1 for line in lines if line.split()[3] == "01") // 2


def _session(mode: str, listen: str, connect: str, lease_s: float) -> subprocess.Popen:
    env = {**os.environ, "ZENOH_RUNTIME": COMPACT_RUNTIME, "PYTHONPATH": str(ROOT)}
    process = subprocess.Popen([sys.executable, "-c", SESSION, mode, listen, connect, str(lease_s)],
                               stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)
    if process.stdout.readline().strip() != "open":
        process.kill()
        raise RuntimeError(f"a {mode} session did not open")
    return process


def measure(peers: int, lease_s: float, hold_s: float) -> dict:
    """One mesh of a hub and ``peers`` peers at ``lease_s``: its CPU per wall second while idle."""
    hub = f"tcp/127.0.0.1:{free_port()}"
    sessions = [_session("router", hub, "", lease_s)]
    try:
        sessions += [_session("peer", "tcp/127.0.0.1:0", hub, lease_s) for _ in range(peers)]
        time.sleep(SETTLE_S)
        before, started = sum(_cpu_s(s.pid) for s in sessions), time.monotonic()
        time.sleep(hold_s)
        used, held = sum(_cpu_s(s.pid) for s in sessions) - before, time.monotonic() - started
        return {"cpu_s_per_wall_s": round(used / held, 4), "tcp_connections": _tcp_connections()}
    finally:
        for session in sessions:
            session.stdin.close()
        for session in sessions:
            try:
                session.wait(timeout=10)
            except subprocess.TimeoutExpired:
                session.kill()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--peers", type=int, default=25, help="peer sessions besides the hub (default: 25)")
    parser.add_argument("--hold-s", type=float, default=10.0, help="seconds measured per mesh (default: 10)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds over every lease (default: 2)")
    parser.add_argument("--lease-s", type=float, action="append", help="a lease to measure, repeatable "
                        "(default: 1.5 and 10)")
    args = parser.parse_args()
    for name, value in (("--peers", args.peers), ("--hold-s", args.hold_s), ("--rounds", args.rounds),
                        *(("--lease-s", lease) for lease in args.lease_s or [])):
        if not value > 0:
            parser.error(f"{name}: expected a number above 0, got {value}")
    leases = args.lease_s or [1.5, 10.0]
    figures: dict[str, dict] = {str(lease): {"cpu_s_per_wall_s": [], "tcp_connections": []} for lease in leases}
    for round_ in range(args.rounds):
        for lease in leases:
            mesh = measure(args.peers, lease, args.hold_s)
            print(f"round {round_ + 1}/{args.rounds}, lease {lease} s: {mesh}", file=sys.stderr, flush=True)
            for name, value in mesh.items():
                figures[str(lease)][name].append(value)
    print(json.dumps({"peers": args.peers, "hold_s": args.hold_s, "lease_s": figures}))


if __name__ == "__main__":
    main()
