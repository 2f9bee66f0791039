"""``cross view``: the command, its checks, and the loop that pushes frames to the page.

Everything a user can get wrong is checked before anything starts, and refused with one
``error:`` line and exit 2 (``cross.cli`` prints it): the ``--listen`` address, the rate, the
camera's settings, the replay file, the zenoh settings and credentials, a port in use.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import os
import signal
import sys

import msgspec

from cross import field
from cross.config import COMPACT_RUNTIME, ConfigError, SessionConfig, add_session_flags, session_config
from cross.session import open_session
from cross.view.live import STATUS_PERIOD_S, MatchState, Slots
from cross.view.replay import read_replay
from cross.view.server import WebServer, bind
from cross.view.sources import CHOOSE_PERIOD_S, Sources
from cross.view.stream import RateCap

DEFAULT_LISTEN = "127.0.0.1:8765"
MAX_HZ = 20.0
# The simulator's camera (sim_bridge/constants.py: CAMERA_HALF_FOV_RAD, and CAMERA_RANGE_M of the
# ball), which cross may not import; tests/cross/view checks that the two agree.
CAMERA_FOV_DEG = 70.0
CAMERA_RANGE_M = 3.5
_VIEW_SESSION = SessionConfig(mode="client", listen=[])  # joins the hub, offers nothing


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="a live web view of the match (or a replay), at http://" + DEFAULT_LISTEN)
    p.add_argument("--listen", default=DEFAULT_LISTEN, metavar="HOST:PORT",
                   help=f"where the page is served (default {DEFAULT_LISTEN}: loopback only)")
    p.add_argument("--replay", metavar="FILE", help="play a truth recording (--record-dir) instead of a live match")
    p.add_argument("--max-hz", type=float, default=MAX_HZ, help=f"frames pushed per second, at most {MAX_HZ:g}")
    p.add_argument("--manager", default="*", help="whose status to show (default: every manager)")
    p.add_argument("--camera-fov-deg", type=float, default=CAMERA_FOV_DEG,
                   help=f"the cameras' horizontal field of view (default {CAMERA_FOV_DEG:g}, the simulator's)")
    p.add_argument("--camera-range-m", type=float, default=CAMERA_RANGE_M,
                   help=f"how far the drawn cone reaches (default {CAMERA_RANGE_M:g}, the simulator's ball range)")
    add_session_flags(p)
    p.set_defaults(run=run)


def parse_listen(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:  # 0: any free port
        raise ConfigError(f"--listen {text!r}: expected HOST:PORT, e.g. {DEFAULT_LISTEN}")
    return host, int(port)


def hello(args: argparse.Namespace, recording: dict | None) -> str:
    """What every page gets first: the mode, the pitch, the cameras and, in a replay, the recording."""
    return msgspec.json.encode({
        "type": "hello", "mode": "live" if recording is None else "replay", "max_hz": args.max_hz,
        "field": {"length_m": field.LENGTH_M, "width_m": field.WIDTH_M, "goal_width_m": field.GOAL_WIDTH_M,
                  "goal_depth_m": field.GOAL_DEPTH_M},
        "camera": {"fov_rad": math.radians(args.camera_fov_deg), "range_m": args.camera_range_m},
        "recording": recording,
    }).decode()


def _checked(args: argparse.Namespace) -> tuple[tuple[str, int], dict | None]:
    if not 0 < args.max_hz <= MAX_HZ:
        raise ConfigError(f"--max-hz {args.max_hz:g}: expected more than 0 and at most {MAX_HZ:g}")
    if not 0 < args.camera_fov_deg < 360 or not 0 < args.camera_range_m <= 100:
        raise ConfigError("--camera-fov-deg/--camera-range-m: expected 0 < fov < 360 and 0 < range <= 100")
    listen = parse_listen(args.listen)
    return listen, None if args.replay is None else read_replay(args.replay)


def run(args: argparse.Namespace) -> int:
    (host, port), recording = _checked(args)
    cfg = None if recording is not None else session_config(args, _VIEW_SESSION)
    # An observer needs no more than one zenoh thread, as the manager's children (a user's own
    # ZENOH_RUNTIME wins); zenoh reads it when it starts its runtime, at the first session.
    os.environ.setdefault("ZENOH_RUNTIME", COMPACT_RUNTIME)
    try:
        sock = bind(host, port)
    except OSError as error:
        raise ConfigError(f"--listen {args.listen}: {error.strerror or error}") from None
    server = WebServer(sock, hello(args, recording))
    try:
        if cfg is None:
            print(f"view: {server.url} (replay of {args.replay})", flush=True)
            return asyncio.run(_serve(server, None, None, args))
        with open_session(cfg) as session:
            print(f"view: {server.url} (live, hub {', '.join(cfg.connect)})", flush=True)
            return asyncio.run(_serve(server, session, MatchState(), args))
    finally:
        sock.close()  # already closed by the server once it ran; not when the session was refused


async def _serve(server: WebServer, session, state: MatchState | None, args: argparse.Namespace) -> int:
    """Serve until SIGINT/SIGTERM; with a session, push the match's state at most ``max_hz``."""
    loop = asyncio.get_running_loop()
    stop, wake = asyncio.Event(), asyncio.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(signum, stop.set)
    await server.start()
    tasks = []
    sources = None
    try:
        if session is not None:
            slots = Slots(lambda: _wake_from_zenoh(loop, wake))
            sources = Sources(session, slots, state)
            tasks = [asyncio.create_task(_push(server, slots, state, wake, 1.0 / args.max_hz)),
                     asyncio.create_task(_poll_status(session, state, wake, args.manager)),
                     asyncio.create_task(_choose(sources, server))]
        await stop.wait()
    finally:
        for task in tasks:
            task.cancel()
        for task in tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if sources is not None:
            sources.close()
        await server.stop()
    print("view: stopped", file=sys.stderr, flush=True)
    return 0


def _wake_from_zenoh(loop: asyncio.AbstractEventLoop, wake: asyncio.Event) -> None:
    """Set ``wake`` from a zenoh callback thread; a sample that arrives as the loop closes wakes nothing."""
    with contextlib.suppress(RuntimeError):
        loop.call_soon_threadsafe(wake.set)


async def _push(server: WebServer, slots: Slots, state: MatchState, wake: asyncio.Event, period_s: float) -> None:
    """A frame whenever something new arrived, at most one per ``period_s`` in the long run
    (:class:`~cross.view.stream.RateCap`: snapshots that come at that rate with a little jitter
    are each pushed at once, not held back to a strict period); nothing is decoded while no page
    is connected (the slots keep the newest of everything meanwhile)."""
    loop = asyncio.get_running_loop()
    cap = RateCap(period_s)
    while True:
        await wake.wait()
        wake.clear()
        if (wait := cap.due - loop.time()) > 0:
            await asyncio.sleep(wait)
        cap.ready(loop.time())
        if not server.clients:
            slots.rearm()
            continue
        state.take(slots)
        server.broadcast(state.frame().decode())


async def _choose(sources: Sources, server: WebServer) -> None:
    while True:
        sources.choose(watched=bool(server.clients))
        await asyncio.sleep(CHOOSE_PERIOD_S)


async def _poll_status(session, state: MatchState, wake: asyncio.Event, manager: str) -> None:
    while True:
        await asyncio.to_thread(state.poll_status, session, manager)
        wake.set()
        await asyncio.sleep(STATUS_PERIOD_S)
