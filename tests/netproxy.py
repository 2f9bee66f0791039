"""A lossy, slow link in user space: a relay that adds delay and loss between a zenoh session and
the endpoint it connects to (this kernel has no ``netem``).

Point one session's ``connect`` at the relay (``tcp/127.0.0.1:<listen port>``) and the relay at
the real endpoint; everything else stays as it was. What it simulates, honestly:

- **TCP** (zenoh ``tcp/`` links, the project's default). A relay sees a byte stream, not
  segments, so it cannot lose data, and neither would the kernel let the application see loss:
  TCP retransmits. What the application sees of a lost segment is *lateness*: the bytes arrive
  one retransmission timeout later, and everything behind them waits (head-of-line blocking).
  So each chunk read is delayed by ``delay_s``, and with probability ``loss`` it is held for a
  retransmission timeout more (``rto_s``, doubled for each loss in a row, as TCP backs off), all
  in order. A link with 20 % loss therefore shows up as bursts of lateness, not as missing data.
- **UDP** (zenoh ``udp/`` links, best effort). Each datagram is delayed by ``delay_s``, and
  dropped with probability ``loss``: real loss, which zenoh's best-effort channel does not repair.

Both directions get the same treatment and their own random stream, drawn from a seeded numpy
Generator, so a run is reproducible for the same traffic. Counters (chunks or datagrams passed,
delayed by loss, dropped) are kept in :class:`LinkStats`.

Command line: ``python tests/netproxy.py --listen 127.0.0.1:17447 --to 10.77.0.1:7447
--delay-ms 100 --loss 0.2 --seed 1 [--udp]``; on SIGTERM/SIGINT it prints its counters as one
JSON line and exits 0 (its first line, ``{"listening": ...}``, says it is ready). A bad flag is one ``error:`` line and exit code 2.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

_CHUNK_BYTES = 65536
MAX_RTO_S = 3.0  # where a run of losses stops backing off


@dataclass
class LinkStats:
    """What the relay did, over both directions."""

    connections: int = 0
    passed: int = 0  # chunks (TCP) or datagrams (UDP) forwarded
    late: int = 0  # TCP chunks held a retransmission timeout for a simulated loss
    dropped: int = 0  # UDP datagrams dropped
    bytes: int = 0


@dataclass(frozen=True)
class Impairment:
    """How bad the link is: fixed one-way delay, loss probability, and (TCP) the first
    retransmission timeout a loss costs."""

    delay_s: float = 0.1
    loss: float = 0.2
    rto_s: float = 0.2

    def __post_init__(self) -> None:
        if not 0 <= self.loss < 1:
            raise ValueError(f"loss {self.loss} is not a probability in [0, 1)")
        if self.delay_s < 0 or self.rto_s <= 0:
            raise ValueError("delay must be >= 0 and the retransmission timeout > 0")


def _address(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise ValueError(f"{text!r} is not HOST:PORT")
    return host, int(port)


class _Stream:
    """One direction of a TCP connection: chunks released in order at their due time."""

    def __init__(self, impairment: Impairment, rng: np.random.Generator, stats: LinkStats) -> None:
        self.impairment, self.rng, self.stats = impairment, rng, stats
        self.release_at = 0.0
        self.losses_in_a_row = 0

    def due(self, now: float) -> float:
        """When a chunk read at ``now`` may be written: after the delay, after any simulated
        retransmission, and never before the chunk ahead of it."""
        due = now + self.impairment.delay_s
        if self.rng.random() < self.impairment.loss:
            self.stats.late += 1
            self.losses_in_a_row += 1
            due += min(self.impairment.rto_s * 2 ** (self.losses_in_a_row - 1), MAX_RTO_S)
        else:
            self.losses_in_a_row = 0
        self.release_at = max(self.release_at, due)
        return self.release_at

    async def pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        queue: asyncio.Queue[tuple[float, bytes]] = asyncio.Queue()

        async def deliver() -> None:
            while (item := await queue.get()) is not None:
                due, chunk = item
                await asyncio.sleep(max(0.0, due - time.monotonic()))
                writer.write(chunk)
                await writer.drain()
                self.stats.passed += 1
                self.stats.bytes += len(chunk)

        sender = asyncio.create_task(deliver())
        try:
            while chunk := await reader.read(_CHUNK_BYTES):
                queue.put_nowait((self.due(time.monotonic()), chunk))
            queue.put_nowait(None)
            await sender
        finally:
            sender.cancel()
            writer.close()


class TcpRelay:
    """Relays every TCP connection made to ``listen`` to ``target``, impaired both ways."""

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], impairment: Impairment,
                 rng: np.random.Generator) -> None:
        self.listen, self.target, self.impairment = listen, target, impairment
        self.up_rng, self.down_rng = rng.spawn(2)
        self.stats = LinkStats()

    async def _connection(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.stats.connections += 1
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.target)
        except OSError:
            writer.close()
            return
        up = _Stream(self.impairment, self.up_rng, self.stats)
        down = _Stream(self.impairment, self.down_rng, self.stats)
        results = await asyncio.gather(up.pump(reader, up_writer), down.pump(up_reader, writer),
                                       return_exceptions=True)
        for result in results:
            if isinstance(result, BaseException) and not isinstance(result, (OSError, asyncio.CancelledError)):
                raise result

    async def serve(self, ready: asyncio.Event, stop: asyncio.Event) -> None:
        """Relay until ``stop`` is set; ``ready`` is set once the relay listens."""
        server = await asyncio.start_server(self._connection, *self.listen)
        async with server:
            ready.set()
            await stop.wait()


class _UdpSide(asyncio.DatagramProtocol):
    def __init__(self, on_datagram) -> None:
        self.on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr) -> None:
        self.on_datagram(data, addr)


class UdpRelay:
    """Relays UDP datagrams sent to ``listen`` to ``target`` and the answers back (one upstream
    socket per client address), each delayed and dropped with probability ``loss``."""

    def __init__(self, listen: tuple[str, int], target: tuple[str, int], impairment: Impairment,
                 rng: np.random.Generator) -> None:
        self.listen, self.target, self.impairment = listen, target, impairment
        self.up_rng, self.down_rng = rng.spawn(2)
        self.stats = LinkStats()
        self._upstreams: dict[tuple, asyncio.DatagramTransport] = {}
        self._opening: dict[tuple, list[bytes]] = {}  # clients whose upstream socket is being opened

    def _send_later(self, rng: np.random.Generator, send, data: bytes) -> None:
        if rng.random() < self.impairment.loss:
            self.stats.dropped += 1
            return

        def sent() -> None:
            send(data)
            self.stats.passed += 1
            self.stats.bytes += len(data)

        asyncio.get_running_loop().call_later(self.impairment.delay_s, sent)

    async def serve(self, ready: asyncio.Event, stop: asyncio.Event) -> None:
        """Relay until ``stop`` is set; ``ready`` is set once the relay listens."""
        loop = asyncio.get_running_loop()
        downstream, _ = await loop.create_datagram_endpoint(lambda: _UdpSide(self._from_client), local_addr=self.listen)
        self._downstream = downstream
        try:
            ready.set()
            await stop.wait()
        finally:
            downstream.close()
            for transport in self._upstreams.values():
                transport.close()

    def _from_client(self, data: bytes, client) -> None:
        upstream = self._upstreams.get(client)
        if upstream is not None:
            self._send_later(self.up_rng, upstream.sendto, data)
        elif client in self._opening:
            self._opening[client].append(data)  # sent once its upstream socket is open
        else:
            self.stats.connections += 1
            self._opening[client] = [data]
            asyncio.ensure_future(self._open_upstream(client))

    async def _open_upstream(self, client) -> None:
        loop = asyncio.get_running_loop()

        def back(data: bytes, _addr) -> None:
            self._send_later(self.down_rng, lambda d: self._downstream.sendto(d, client), data)

        try:
            upstream, _ = await loop.create_datagram_endpoint(lambda: _UdpSide(back), remote_addr=self.target)
        except OSError:
            # no route (the link is down): what waited is lost, the client's next datagram retries
            self.stats.dropped += len(self._opening.pop(client))
            return
        self._upstreams[client] = upstream
        for data in self._opening.pop(client):
            self._send_later(self.up_rng, upstream.sendto, data)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python tests/netproxy.py", description="A relay that adds delay and loss.")
    p.add_argument("--listen", required=True, help="HOST:PORT the relay listens on")
    p.add_argument("--to", required=True, help="HOST:PORT it relays to")
    p.add_argument("--delay-ms", type=float, default=100.0, help="one-way delay (default 100)")
    p.add_argument("--loss", type=float, default=0.2, help="loss probability (default 0.2)")
    p.add_argument("--rto-ms", type=float, default=200.0, help="TCP: first retransmission timeout a loss costs")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--udp", action="store_true", help="relay UDP datagrams (drop them) instead of TCP")
    return p


async def _run(relay: TcpRelay | UdpRelay) -> None:
    ready, stop = asyncio.Event(), asyncio.Event()
    loop = asyncio.get_running_loop()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    serving = asyncio.create_task(relay.serve(ready, stop))
    await asyncio.wait([serving, asyncio.create_task(ready.wait())], return_when=asyncio.FIRST_COMPLETED)
    if ready.is_set():
        print(json.dumps({"listening": "{}:{}".format(*relay.listen)}), flush=True)
    await serving


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        impairment = Impairment(delay_s=args.delay_ms / 1000, loss=args.loss, rto_s=args.rto_ms / 1000)
        listen, target = _address(args.listen), _address(args.to)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kind = UdpRelay if args.udp else TcpRelay
    relay = kind(listen, target, impairment, np.random.default_rng(args.seed))
    try:
        asyncio.run(_run(relay))
    except OSError as exc:
        print(f"error: relay on {args.listen}: {exc.strerror}", file=sys.stderr)
        return 2
    print(json.dumps(asdict(relay.stats)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
