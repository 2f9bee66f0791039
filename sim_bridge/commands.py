"""The command buffer: every robot's newest command and head, as the simulator steps with them.

A command or head is for the tick whose sensors it was computed from, so one for a tick the
simulator has not published yet is forged or broken: it is refused and counted, and cannot pin
a robot (a far-future tick would otherwise outrank every real command that follows). One older
than the robot's newest is late and ignored.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec

from cross.messages import Command, Head


@dataclass
class Commands:
    """The newest command and head of every robot, and which commands have already been used."""

    robots: list[str]
    tick: int = -1  # the newest tick published: nothing may be for a later one
    latest: dict[str, Command] = field(default_factory=dict)
    heads: dict[str, Head] = field(default_factory=dict)
    refused: int = 0  # commands and heads for a tick not yet published
    _used: set[str] = field(default_factory=set)

    def put_command(self, robot: str, command: Command) -> None:
        if command.tick > self.tick:
            self.refused += 1
            return
        held = self.latest.get(robot)
        if held is None or command.tick >= held.tick:
            self.latest[robot] = command
            self._used.discard(robot)

    def put_head(self, robot: str, head: Head) -> None:
        if head.tick > self.tick:
            self.refused += 1
            return
        held = self.heads.get(robot)
        if held is None or head.tick >= held.tick:
            self.heads[robot] = head

    def missing(self, tick: int) -> list[str]:
        """Robots whose newest command is older than ``tick``, or whose newest head is, if they
        send heads (a robot whose vision steers the head sends one per tick)."""
        return [
            r for r in self.robots
            if r not in self.latest or self.latest[r].tick < tick or (r in self.heads and self.heads[r].tick < tick)
        ]

    def take(self) -> dict[str, Command]:
        """The commands to step with: each robot's newest, without its kick if already used."""
        taken = {}
        for robot, command in self.latest.items():
            if robot in self._used and command.kick_speed_mps > 0:
                command = msgspec.structs.replace(command, kick_speed_mps=0.0)
            taken[robot] = command
            self._used.add(robot)
        return taken
