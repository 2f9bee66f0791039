"""Helpers of the view's tests: the viewer as a subprocess, a small WebSocket client, and a
headless Chromium driven over the DevTools protocol (bounded waits only)."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from cross.messages import BallState, RobotState, Truth
from sim_bridge.recording import Header, TruthRecorder, recording_path

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
NO_CHROMIUM = "Chromium is not installed (make test-tools installs Debian's chromium where apt-get runs as root)"


def env() -> dict[str, str]:
    """The environment of a child that runs this tree's code."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


@contextlib.contextmanager
def viewer(*args: str, timeout_s: float = 30.0) -> Iterator[tuple[subprocess.Popen, str]]:
    """``cross view ARGS`` running: (its process, the URL it printed); stopped with SIGTERM after."""
    proc = subprocess.Popen([sys.executable, "-m", "cross.cli", "view", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env(), start_new_session=True)
    try:
        line = _first_line(proc, timeout_s)
        assert line.startswith("view: http://"), f"the viewer said {line!r}; stderr: {proc.stderr.read()[-2000:] if proc.poll() is not None else ''}"
        yield proc, line.split()[1]
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def _first_line(proc: subprocess.Popen, timeout_s: float) -> str:
    import selectors

    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout_s):
            return ""
    return proc.stdout.readline().strip()


def write_recording(folder: Path, ticks: int, outcome: str = "goal") -> Path:
    """A recording of ``ticks`` truths: four robots and the ball on straight lines, as the
    simulator's own recorder writes it."""
    path = recording_path(folder, "midfield", 1, 0)
    with TruthRecorder(path, Header(scenario="midfield", seed=1, trial=0, dt_s=0.05)) as recorder:
        for tick in range(ticks):
            t = tick * 0.05
            robots = [RobotState(team=team, robot=robot, x_m=round(sign * (0.5 + robot) - 0.01 * tick * sign, 4),
                                 y_m=round(0.8 * robot - 1.2 + 0.005 * tick, 4), theta_rad=0.1 * robot)
                      for team, sign in (("blue", -1.0), ("red", 1.0)) for robot in (1, 2)]
            recorder.truth(Truth(tick=tick, stamp_ns=1, sim_time_s=t, ball=BallState(x_m=0.3 + 0.02 * tick, y_m=-0.1),
                                 robots=robots))
        recorder.outcome(outcome, ticks * 0.05)
    return path


class WebSocketClient:
    """A client that speaks just enough RFC 6455 for the tests (it masks, as clients must)."""

    def __init__(self, host: str, port: int, path: str = "/ws", headers: dict[str, str] | None = None,
                 timeout_s: float = 10.0) -> None:
        self.sock = socket.create_connection((host, port), timeout=timeout_s)
        key = base64.b64encode(os.urandom(16)).decode()
        extra = "".join(f"{k}: {v}\r\n" for k, v in (headers or {}).items())
        host_header = "" if headers and "Host" in headers else f"Host: {host}:{port}\r\n"
        self.sock.sendall((f"GET {path} HTTP/1.1\r\n{host_header}Upgrade: websocket\r\nConnection: Upgrade\r\n"
                           f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n{extra}\r\n").encode())
        self.file = self.sock.makefile("rb")
        self.status = int(self.file.readline().split()[1])
        self.headers = {}
        while (line := self.file.readline().decode().strip()):
            name, _, value = line.partition(":")
            self.headers[name.strip().lower()] = value.strip()
        self.key = key

    def recv(self) -> tuple[int, bytes]:
        """The next frame: (opcode, payload); the server's frames are never masked."""
        b0, b1 = self.file.read(2)
        n = b1 & 0x7F
        if n == 126:
            n = int.from_bytes(self.file.read(2), "big")
        elif n == 127:
            n = int.from_bytes(self.file.read(8), "big")
        assert not b1 & 0x80, "a server frame was masked"
        return b0 & 0x0F, self.file.read(n)

    def send(self, opcode: int, payload: bytes, masked: bool = True) -> None:
        n = len(payload)
        head = bytes([0x80 | opcode]) + (bytes([0x80 * masked | n]) if n < 126 else
                                         bytes([0x80 * masked | 126]) + n.to_bytes(2, "big"))
        if masked:
            mask = os.urandom(4)
            payload = mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self.sock.sendall(head + payload)

    def message(self) -> dict:
        """The next text frame, decoded as JSON."""
        while True:
            opcode, payload = self.recv()
            if opcode == 1:
                return json.loads(payload)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.close()


def ws_for(url: str, **kwargs) -> WebSocketClient:
    host, port = url.removeprefix("http://").rstrip("/").rsplit(":", 1)
    return WebSocketClient(host, int(port), **kwargs)


class Chromium:
    """Headless Chromium showing one page, driven over its DevTools WebSocket."""

    def __init__(self, url: str, profile: Path, size: tuple[int, int] = (1360, 800)) -> None:
        profile.mkdir(parents=True, exist_ok=True)
        self.log = profile / "chromium.log"
        with self.log.open("w") as log:  # a file, not a pipe nobody reads: chromium logs a lot
            self.proc = subprocess.Popen(
                [CHROMIUM, "--headless=new", "--disable-gpu", "--no-sandbox", "--no-first-run",
                 "--no-default-browser-check", "--remote-debugging-port=0", f"--user-data-dir={profile}",
                 f"--window-size={size[0]},{size[1]}", url],
                stdout=log, stderr=log, start_new_session=True)
        self._id = 0
        try:
            self.cdp = self._connect(profile / "DevToolsActivePort", time.monotonic() + 60)
            pages = [t for t in self.call("Target.getTargets")["targetInfos"] if t["type"] == "page"]
            target = pages[0]["targetId"]  # the one tab, showing the page: visible, so it animates
            self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        except BaseException:
            self.close()
            raise

    def _connect(self, port_file: Path, deadline: float) -> WebSocketClient:
        """The browser's DevTools socket, from the port file chromium writes in its profile."""
        while time.monotonic() < deadline and self.proc.poll() is None:
            lines = port_file.read_text().split() if port_file.exists() else []
            if len(lines) == 2:
                return WebSocketClient("127.0.0.1", int(lines[0]), lines[1], timeout_s=60)
            time.sleep(0.1)
        raise RuntimeError(f"chromium did not start (exit {self.proc.poll()}): {self.log.read_text()[-1500:]}")

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        self.cdp.send(1, json.dumps(message).encode())
        while True:
            reply = self.cdp.message()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", self.session, expression=expression, returnByValue=True)
        return result["result"].get("value")

    def drawn(self) -> dict:
        """What the page says it drew last (the #drawn mirror)."""
        text = self.evaluate("document.getElementById('drawn') ? document.getElementById('drawn').textContent : '{}'")
        return json.loads(text or "{}")

    def screenshot(self, path: Path) -> Path:
        data = self.call("Page.captureScreenshot", self.session, format="png")["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        if getattr(self, "cdp", None) is not None:
            self.cdp.close()
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()


def wait_until(predicate, timeout_s: float, every_s: float = 0.25):
    """The first true value of ``predicate()`` within ``timeout_s``, else the last one."""
    deadline = time.monotonic() + timeout_s
    value = predicate()
    while not value and time.monotonic() < deadline:
        time.sleep(every_s)
        value = predicate()
    return value


def state_frame_until(url: str, done, timeout_s: float) -> dict | None:
    """State frames from the viewer at ``url`` until ``done(frame)``; that frame, or None at the timeout."""
    client = ws_for(url)
    client.sock.settimeout(2.0)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            try:
                frame = client.message()
            except (TimeoutError, OSError):
                continue
            if frame["type"] == "state" and done(frame):
                return frame
        return None
    finally:
        client.close()
