"""The trial runner: plays a launch's trials on the bridge, tick by tick.

- **lockstep**: physics steps once every present robot's command for the tick (``tick`` at least
  the tick of the sensors) has arrived, and its head for the tick if it sends heads, or when
  ``tick_deadline_s`` passes; a missed deadline is counted, logged and reported in the trial's
  result line, and the late robot keeps its last command. With everything in time, a seed gives
  the same trajectory on every run.
- **realtime**: physics steps at wall-clock rate with the latest command of each robot.

A command's kick is used once: a robot whose command is reused (late, or realtime between
commands) walks on but does not kick again. At start-up the runner re-publishes the first tick
until every present robot has answered once or ``startup_timeout_s`` passes, so roles may start
after the simulator. Each finished trial is one JSON line on the results stream (``scenario``,
``seed``, ``trial``, ``outcome``, ``t_outcome_s``, ``deadline_misses``, the tags, and
``errors``: how wrong the attacking team's perception was, from
:mod:`sim_bridge.perception_audit`).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import time
from pathlib import Path
from typing import TextIO

import msgspec

from cross.shutdown import Shutdown
from sim_bridge.constants import CONTROL_DT_S
from sim_bridge.perception_audit import PerceptionAudit
from sim_bridge.progress import Progress, load_progress, save_progress
from sim_bridge.recording import Header, TruthRecorder, recording_path
from sim_bridge.settings import Options
from sim_bridge.transport import Bridge
from sim_bridge.trial import Observation, Trial
from sim_bridge.world import Client, connect

_STARTUP_REPUBLISH_S = 0.25
_MISSES_LOGGED_IN_FULL = 10
_log = logging.getLogger("sim_bridge.bridge")


class TrialRunner:
    """Plays the trials of :class:`Options` on a :class:`Bridge`."""

    def __init__(self, options: Options, bridge: Bridge, shutdown: Shutdown, out: TextIO) -> None:
        self.options, self.bridge, self.shutdown, self.out = options, bridge, shutdown, out
        self.tick = 0
        self.started = False
        self.total_misses = 0
        attackers = [p.key for p in options.scenario.robots
                     if p.team == options.scenario.attacking_team and p.key not in options.absent]
        self.audit = PerceptionAudit(bridge.loop.bus, attackers, bridge.decoder)

    def run(self, progress: Path | None = None) -> None:
        """Plays ``trials`` trials, or trial after trial until stopped when ``trials`` is 0; with
        a ``progress`` file, from where an earlier bridge of the same launch left off."""
        first, count = self.options.settings.first_trial, self.options.settings.trials
        end = None if count == 0 else first + count
        saved = load_progress(progress)
        if saved is not None and saved.next_trial > first:
            _log.info("resuming at trial %d, tick %d (%s)", saved.next_trial, saved.tick, progress)
            first, self.tick = saved.next_trial, saved.tick
        trials = itertools.count(first) if end is None else range(first, end)
        physics = connect()  # one physics client for every trial: each trial's world empties it first
        try:
            for trial in trials:
                if self.shutdown:
                    return
                if self._play(trial, physics) and progress is not None:
                    save_progress(progress, Progress(next_trial=trial + 1, tick=self.tick))
        finally:
            physics.disconnect()

    def _play(self, number: int, physics: Client) -> bool:
        """Play trial ``number`` on ``physics``; whether it reached an outcome (else it was aborted)."""
        options = self.options
        with self._trial(number, physics) as trial, self._recorder(number) as recorder:
            obs = trial.reset()
            self._emit(obs, number, recorder)
            if not self.started:
                self._await_roles(obs, number)
                self.started = True
            misses = 0
            next_step_at = time.monotonic() + CONTROL_DT_S
            while trial.outcome is None and not self.shutdown:
                if options.settings.mode == "lockstep":
                    misses += self._await_commands(obs.tick)
                else:
                    self._await_time(next_step_at)
                    next_step_at = max(next_step_at + CONTROL_DT_S, time.monotonic())
                if self.shutdown:
                    break
                obs = trial.step(self.bridge.commands.take(), self.bridge.commands.heads)
                self._emit(obs, number, recorder)
            if trial.outcome is not None and options.settings.mode == "lockstep":
                # Every role steps the tick that ends the trial (a learning robot credits its play
                # with the outcome there) before the next trial, or the end of the launch.
                self._await_commands(obs.tick)
            self.tick = obs.tick + 1
            if trial.outcome is None:
                aborted = msgspec.structs.replace(obs.referee, state="finished", outcome="aborted",
                                                  t_outcome_s=obs.sim_time_s)
                self.bridge.publish_referee(aborted)
                _log.info("trial %d aborted at %.2f s", number, obs.sim_time_s)
                return False
            self.audit.settle(obs.tick - 1, self.bridge.receive_until)
            errors = self.audit.summary(trial.first_tick, obs.tick - 1)
            self._result(number, trial.outcome.kind, trial.outcome.t_s, misses, errors)
            if recorder is not None:
                recorder.outcome(trial.outcome.kind, trial.outcome.t_s)
            return True

    def _trial(self, number: int, physics: Client) -> Trial:
        options = self.options
        return Trial(options.scenario, options.settings.seed, number, absent=options.absent, first_tick=self.tick,
                     vision_noise=options.settings.vision_noise, limbs=options.settings.limbs, physics=physics)

    def _recorder(self, number: int) -> TruthRecorder | contextlib.nullcontext[None]:
        options = self.options
        recorded = options.settings.record_trials
        if options.record_dir is None or (recorded is not None and number >= options.settings.first_trial + recorded):
            return contextlib.nullcontext(None)
        path = recording_path(options.record_dir, options.scenario.name, options.settings.seed, number)
        return TruthRecorder(path, Header(scenario=options.scenario.name, seed=options.settings.seed, trial=number,
                                          dt_s=CONTROL_DT_S, attacking_team=options.scenario.attacking_team))

    def _emit(self, obs: Observation, number: int, recorder: TruthRecorder | None) -> None:
        # recorded before publishing stamps the wall clock: recordings of a seed are identical files
        if recorder is not None:
            recorder.truth(obs.truth)
        self.audit.truth(obs.truth)
        self.bridge.publish(obs, number)

    def _await_roles(self, obs: Observation, number: int) -> None:
        """Re-publish the first tick until every robot answered once, or the start-up timeout."""
        deadline = time.monotonic() + self.options.settings.startup_timeout_s
        commands = self.bridge.commands
        republish_at = time.monotonic() + _STARTUP_REPUBLISH_S
        while (missing := [r for r in commands.robots if r not in commands.latest]) and not self.shutdown:
            now = time.monotonic()
            if now >= deadline:
                _log.warning("start-up: no command from %s after %.1f s; playing without waiting",
                             ", ".join(missing), self.options.settings.startup_timeout_s)
                return
            if now >= republish_at:
                self.bridge.publish(obs, number)
                republish_at = now + _STARTUP_REPUBLISH_S
            self.bridge.receive_until(min(deadline, republish_at))
        # Over zenoh, heads of the first tick may come over other links than the commands, and
        # the last re-publication still ripples through branches off the commands' path (a
        # teammate's team state, which its mate's decision waits for on the next tick): let them
        # arrive, so that the first step sees the same heads in every run. Hosted roles hand
        # over through one queue in the order they publish: all of that is in already.
        if not self.bridge.hosts_roles:
            grace_until = time.monotonic() + _STARTUP_REPUBLISH_S
            while not self.shutdown and time.monotonic() < grace_until:
                self.bridge.receive_until(grace_until)
        _log.info("start-up: every robot answered")

    def _await_commands(self, tick: int) -> int:
        """Wait for every robot's command of ``tick``; 1 if the deadline passed first, else 0."""
        deadline = time.monotonic() + self.options.settings.tick_deadline_s
        commands = self.bridge.commands
        while (missing := commands.missing(tick)) and not self.shutdown:
            if time.monotonic() >= deadline:
                self._missed(tick, missing)
                return 1
            self.bridge.receive_until(deadline)
        return 0

    def _await_time(self, step_at: float) -> None:
        while not self.shutdown and time.monotonic() < step_at:
            self.bridge.receive_until(step_at)

    def _missed(self, tick: int, missing: list[str]) -> None:
        self.total_misses += 1
        if self.total_misses <= _MISSES_LOGGED_IN_FULL or self.total_misses % 100 == 0:
            _log.warning("tick %d: stepped after the %.2f s deadline without the command of %s (%d misses so far)",
                         tick, self.options.settings.tick_deadline_s, ", ".join(missing), self.total_misses)

    def _result(self, number: int, outcome: str, t_s: float, misses: int, errors: dict) -> None:
        options = self.options
        # the audit's summary last: a tag of its name cannot hide it
        line = {"scenario": options.scenario.name, "seed": options.settings.seed, "trial": number, "outcome": outcome,
                "t_outcome_s": round(t_s, 6), "deadline_misses": misses, **options.settings.tags,
                "errors": errors}
        try:
            self.out.write(json.dumps(line) + "\n")
            self.out.flush()
        except BrokenPipeError:  # nobody reads the results any more: playing on is pointless
            _log.warning("stdout closed: stopping after trial %d", number)
            self.shutdown.request()


