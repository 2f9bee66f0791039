"""Lockstep determinism: the same seeded run gives identical results in one process per role
and in one process for all roles, and equals the sequential reference."""

from __future__ import annotations

import queue

import numpy as np
import pytest

from cross import codec, keys
from cross.messages import Odometry, Pose
from cross_harness import Launch, wait_for

ROBOTS = (1, 2, 3)
TICKS = 30
SEED = 42


def _reference() -> dict[tuple[int, int], float]:
    rngs = {r: np.random.default_rng([SEED, r]) for r in ROBOTS}
    x: dict[tuple[int, int], float] = {}
    for t in range(TICKS):
        for r in ROBOTS:
            mates = sum(x[(m, t - 1)] for m in ROBOTS if m != r) if t > 0 else 0.0
            x[(r, t)] = t + 0.5 * mates + rngs[r].normal()
    return x


def _drive(run: Launch) -> dict[tuple[int, int], float]:
    """Play the bridge: publish tick t's odometry, wait for robot 1's output of tick t only (the
    others may lag behind), then the next tick; returns every robot's output by (robot, tick)."""
    session = run.session
    outs: queue.SimpleQueue = queue.SimpleQueue()
    sub = session.declare_subscriber("cross/blue/*/chain/out", outs.put)
    # Declarations travel in order: a role whose heartbeat reaches this later subscriber has
    # learnt of the one above, so no output of tick 0 is published before anyone listens.
    beating: set[str] = set()
    beats = session.declare_subscriber("cross/blue/*/chain/heartbeat", lambda s: beating.add(str(s.key_expr)))
    assert wait_for(lambda: len(beating) == len(ROBOTS), 30), "the roles never all beat"
    beats.undeclare()
    got: dict[tuple[int, int], Pose] = {}
    decoder = codec.Decoder()

    def take(timeout_s: float) -> None:
        sample = outs.get(timeout=timeout_s)
        robot = int(str(sample.key_expr).split("/")[2])
        msg = decoder.decode(str(sample.key_expr), sample.payload.to_bytes(), Pose, str(sample.encoding))
        got[(robot, msg.tick)] = msg

    for t in range(TICKS):
        for r in ROBOTS:
            session.put(keys.sim_key("blue", r, "odometry"), codec.encode(Odometry(tick=t, x_m=float(t), y_m=0.0, theta_rad=0.0)),
                        encoding=codec.encoding_of(Odometry))
        while (1, t) not in got:
            take(10)
    while len(got) < len(ROBOTS) * TICKS:
        take(10)
    sub.undeclare()
    assert all(got[(r, t)].y_m == (2.0 if t > 0 else 0.0) for r in ROBOTS for t in range(TICKS)), "a sync input timed out"
    return {key: msg.x_m for key, msg in got.items()}


@pytest.mark.slow
def test_a_seeded_lockstep_run_is_identical_in_multi_and_single_process(tmp_path):
    results = []
    for extra in ((), ("--single-process",)):
        run = Launch("chain.toml", tmp_path / "runs", *extra)
        try:
            results.append(_drive(run))
        finally:
            code, _, err = run.stop()
            run.close()
        assert code == 0, err
    multi, single = results
    assert multi == single
    assert multi == pytest.approx(_reference(), rel=0, abs=0)
