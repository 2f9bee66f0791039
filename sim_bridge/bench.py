"""``python -m sim_bridge bench [--json]``: how much faster than real time the simulator runs.

Both figures are simulated seconds per wall-clock second, measured in the same run on the
``midfield`` scenario (two attackers against a defender and a goalkeeper) with the stand-in chase
(:mod:`sim_bridge.standin`) driving all four robots:

- ``physics_realtime_factor``: trials played in this process (physics, robots and every sensor of
  every robot, no transport), on one core;
- ``lockstep_realtime_factor``: the bridge process in lockstep with four stand-in role processes
  over zenoh on loopback, measured on the clock beats after start-up.

Targets (issue 5): at least 30 and 10.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import time

from cross import keys
from cross.codec import Decoder
from cross.config import SessionConfig, free_port
from cross.messages import Clock
from cross.session import open_session
from sim_bridge.constants import CONTROL_DT_S
from sim_bridge.results_stream import take_stdout_for_results
from sim_bridge.scenario import load_scenario
from sim_bridge.standin import chase
from sim_bridge.trial import Trial
from sim_bridge.world import connect

SCENARIO = "midfield"
PHYSICS_SIM_S = 120.0
LOCKSTEP_TRIALS = 3
_PROCESS_TIMEOUT_S = 300.0


def physics_realtime_factor(sim_s: float = PHYSICS_SIM_S, seed: int = 0) -> float:
    """Simulated over wall seconds of trials played in-process until ``sim_s`` are simulated."""
    scenario = load_scenario(SCENARIO)
    simulated, wall, number = 0.0, 0.0, 0
    physics = connect()  # one client for every trial, as the trial runner keeps
    try:
        while simulated < sim_s:
            start = time.perf_counter()
            with Trial(scenario, seed, number, physics=physics) as trial:
                obs = trial.reset()
                while trial.outcome is None:
                    obs = trial.step({key: chase(camera) for key, camera in obs.cameras.items()}, {})
            wall += time.perf_counter() - start
            simulated += obs.sim_time_s
            number += 1
    finally:
        physics.disconnect()
    return simulated / wall


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(10)


def lockstep_realtime_factor(trials: int = LOCKSTEP_TRIALS, seed: int = 0) -> float:
    """Simulated over wall seconds of the bridge in lockstep with four stand-in processes."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    robots = [placement.key for placement in load_scenario(SCENARIO).robots]
    beats: queue.SimpleQueue = queue.SimpleQueue()
    decoder = Decoder()
    with open_session(SessionConfig(listen=[endpoint], connect=[])) as session:
        subscriber = session.declare_subscriber(
            keys.SIM_CLOCK, lambda sample: beats.put((time.monotonic(), sample.payload.to_bytes())))
        connect = ["--zenoh-connect", endpoint]
        standins = [
            subprocess.Popen([sys.executable, "-m", "sim_bridge.standin", "--team", robot.split("/")[0],
                              "--robot", robot.split("/")[1], *connect],
                             start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for robot in robots
        ]
        try:
            bridge = subprocess.run(
                [sys.executable, "-m", "sim_bridge.bridge", "--scenario", SCENARIO, "--seed", str(seed),
                 "--trials", str(trials), "--mode", "lockstep", *connect],
                capture_output=True, text=True, timeout=_PROCESS_TIMEOUT_S, start_new_session=True)
        finally:
            for standin in standins:
                _stop(standin)
        subscriber.undeclare()
    if bridge.returncode != 0:
        raise RuntimeError(f"bridge exited {bridge.returncode}: {bridge.stderr.strip().splitlines()[-1:]}")
    arrivals = []
    while not beats.empty():
        at, payload = beats.get()
        clock = decoder.decode(keys.SIM_CLOCK, payload, Clock)
        if clock is not None:
            arrivals.append((clock.tick, at))
    # start-up re-publishes the first tick: measure from the first beat after it
    first_tick = arrivals[0][0]
    played = [(tick, at) for tick, at in arrivals if tick > first_tick]
    (tick0, at0), (tick1, at1) = played[0], played[-1]
    return (tick1 - tick0) * CONTROL_DT_S / (at1 - at0)


def run(as_json: bool) -> int:
    """The ``bench`` command (it takes file descriptor 1 over); prints the figures."""
    results = take_stdout_for_results()
    figures = {
        "physics_realtime_factor": round(physics_realtime_factor(), 1),
        "lockstep_realtime_factor": round(lockstep_realtime_factor(), 1),
    }
    if as_json:
        results.write(json.dumps(figures) + "\n")
    else:
        for name, value in figures.items():
            results.write(f"{name}: {value}x real time\n")
    results.close()
    return 0
