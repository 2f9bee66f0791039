"""Every robot's six pure steps chained in one thread on a real PyBullet trial, wired as the
node shell wires them in lockstep (same-tick inputs, teammates' states one tick late)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from cross.messages import Command, Head, TeamState
from processes.communication import Communication
from processes.control import Control
from processes.decision import Decision
from processes.localization import Localization
from processes.planning import Planning
from processes.vision import Vision


@dataclass
class Stack:
    team: str
    robot: int
    strategy: str
    vision: Vision = field(default_factory=Vision)
    control: Control = field(default_factory=Control)

    def __post_init__(self) -> None:
        self.localization = Localization(self.team, self.robot)
        self.decision = Decision(self.team, self.robot, self.strategy)
        self.planning = Planning(self.team)
        self.communication = Communication(self.team, self.robot)
        self.intents = []

    def step(self, obs, key: str, team_states: list[TeamState]) -> tuple[Command, Head, TeamState | None]:
        camera, imu, odometry = obs.cameras[key], obs.imus[key], obs.odometries[key]
        tick = obs.tick
        percepts, head = self.vision.step(camera, odometry)
        pose = self.localization.step(percepts, odometry, obs.referee)
        intent = self.decision.step(tick, percepts, pose, team_states, obs.referee, imu)
        self.intents.append(intent)
        motion = self.planning.step(intent, percepts, pose, odometry)
        command = self.control.step(motion, imu, tick)
        state = self.communication.step(tick, intent, pose, percepts, imu)
        return command, head, state


def play(trial, strategies: dict[str, str], max_ticks: int,
         ready: Callable[[dict[str, Stack]], None] = lambda stacks: None):
    """Play ``trial`` with a stack per present robot (``{"blue/1": "reactive", ...}``) until it
    ends or ``max_ticks``; returns the observations and the stacks. ``ready(stacks)`` is called
    once the stacks are built, before the first step (to instrument them, or start a clock)."""
    obs = trial.reset()
    stacks = {key: Stack(key.split("/")[0], int(key.split("/")[1]), strategies[key]) for key in obs.cameras}
    ready(stacks)
    last_states: dict[str, TeamState] = {}
    observations = [obs]
    for _ in range(max_ticks):
        if trial.outcome is not None:
            break
        commands, heads, states = {}, {}, {}
        for key, stack in stacks.items():
            commands[key], heads[key], state = stack.step(obs, key, list(last_states.values()))
            if state is not None:
                states[key] = state
        last_states = states
        obs = trial.step(commands, heads)
        observations.append(obs)
    return observations, stacks
