"""Drawing a recorded trial top-down, so a person can see what happened (needs the ``plot`` extra).

``python -m sim_bridge replay truth-midfield-s1-t0.jsonl --out trial.png`` draws a strip of
frames evenly spaced over the trial; ``--out trial.gif`` an animation. Each frame shows the field,
the goals, every robot (team colour, a line for its heading, a cross when it has fallen) with its
track so far, and the ball with its track.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

from cross.messages import Truth
from sim_bridge.constants import (
    BALL_RADIUS_M,
    GOAL_DEPTH_M,
    GOAL_WIDTH_M,
    HALF_LENGTH_M,
    HALF_WIDTH_M,
    ROBOT_RADIUS_M,
)
from sim_bridge.recording import Recording, RecordingError, read_recording

TEAM_COLOURS = {"blue": "#2f55d4", "red": "#d42f2f"}
GIF_MAX_FRAMES = 150
GIF_FPS = 10


def _field(axes) -> None:
    from matplotlib import patches

    margin = 0.7
    axes.set_facecolor("#3c8d3c")
    axes.set_xlim(-HALF_LENGTH_M - margin, HALF_LENGTH_M + margin)
    axes.set_ylim(-HALF_WIDTH_M - margin, HALF_WIDTH_M + margin)
    axes.set_aspect("equal")
    axes.set_xticks([])
    axes.set_yticks([])
    line = {"color": "white", "linewidth": 1.2, "fill": False}
    axes.add_patch(patches.Rectangle((-HALF_LENGTH_M, -HALF_WIDTH_M), 2 * HALF_LENGTH_M, 2 * HALF_WIDTH_M, **line))
    axes.plot([0, 0], [-HALF_WIDTH_M, HALF_WIDTH_M], color="white", linewidth=1.2)
    axes.add_patch(patches.Circle((0, 0), 0.75, **line))
    for sign in (1, -1):
        mouth = sign * HALF_LENGTH_M
        axes.add_patch(patches.Rectangle((min(mouth, mouth + sign * GOAL_DEPTH_M), -GOAL_WIDTH_M / 2),
                                         GOAL_DEPTH_M, GOAL_WIDTH_M, color="#dddddd", alpha=0.5))


def _frame(axes, truths: list[Truth], upto: int) -> None:
    """Draw the state at ``truths[upto]`` with the tracks before it."""
    from matplotlib import patches

    _field(axes)
    now = truths[upto]
    axes.plot([t.ball.x_m for t in truths[: upto + 1]], [t.ball.y_m for t in truths[: upto + 1]],
              color="orange", linewidth=0.8, alpha=0.8)
    for robot in now.robots:
        colour = TEAM_COLOURS.get(robot.team, "black")
        track = [(r.x_m, r.y_m) for t in truths[: upto + 1] for r in t.robots
                 if (r.team, r.robot) == (robot.team, robot.robot)]
        axes.plot([x for x, _ in track], [y for _, y in track], color=colour, linewidth=0.6, alpha=0.6)
        axes.add_patch(patches.Circle((robot.x_m, robot.y_m), ROBOT_RADIUS_M, color=colour, alpha=0.9))
        axes.plot([robot.x_m, robot.x_m + 0.3 * math.cos(robot.theta_rad)],
                  [robot.y_m, robot.y_m + 0.3 * math.sin(robot.theta_rad)], color=colour, linewidth=1.5)
        if robot.fallen:
            axes.plot(robot.x_m, robot.y_m, marker="x", color="white", markersize=6)
        axes.annotate(str(robot.robot), (robot.x_m, robot.y_m), color="white", fontsize=6, ha="center", va="center")
    axes.add_patch(patches.Circle((now.ball.x_m, now.ball.y_m), BALL_RADIUS_M * 1.5, color="orange", zorder=5))
    axes.set_title(f"t = {now.sim_time_s:.1f} s", fontsize=8)


def _caption(recording: Recording) -> str:
    header = recording.header
    ended = (f"{recording.outcome.outcome} at {recording.outcome.t_outcome_s:.2f} s"
             if recording.outcome else "no outcome (aborted)")
    return f"{header.scenario}, seed {header.seed}, trial {header.trial}: {ended}"


def draw_strip(recording: Recording, out: Path, frames: int) -> None:
    """A PNG of ``frames`` frames evenly spaced from the first tick to the last."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    truths = recording.truths
    count = max(1, min(frames, len(truths)))
    columns = min(count, 3)
    rows = math.ceil(count / columns)
    figure = Figure(figsize=(4.2 * columns, 3.3 * rows + 0.4), dpi=110)
    FigureCanvasAgg(figure)
    for index in range(count):
        upto = round(index * (len(truths) - 1) / max(1, count - 1))
        _frame(figure.add_subplot(rows, columns, index + 1), truths, upto)
    figure.suptitle(_caption(recording), fontsize=10)
    figure.tight_layout()
    figure.savefig(out)


def draw_gif(recording: Recording, out: Path) -> None:
    """An animated GIF of the trial, at most ``GIF_MAX_FRAMES`` frames."""
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    truths = recording.truths
    every = max(1, math.ceil(len(truths) / GIF_MAX_FRAMES))
    figure = Figure(figsize=(6.0, 4.4), dpi=90)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    figure.suptitle(_caption(recording), fontsize=9)

    def update(upto: int):
        axes.clear()
        _frame(axes, truths, upto)
        return []

    animation = FuncAnimation(figure, update, frames=list(range(0, len(truths), every)), blit=False)
    animation.save(out, writer=PillowWriter(fps=GIF_FPS))


def main(recording_file: str, out: str, frames: int) -> int:
    """The ``replay`` command; returns the exit code (2 for a user error)."""
    target = Path(out)
    if target.suffix not in (".png", ".gif"):
        print(f"error: --out {out}: expected a .png or .gif file", file=sys.stderr)
        return 2
    if frames < 1:
        print(f"error: --frames {frames}: expected at least 1", file=sys.stderr)
        return 2
    try:
        recording = read_recording(Path(recording_file))
    except RecordingError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if not recording.truths:
        print(f"error: {recording_file}: the recording holds no truth line", file=sys.stderr)
        return 2
    if importlib.util.find_spec("matplotlib") is None:
        print("error: replay needs matplotlib: install the plot extra (pip install 'cross-qcbr[plot]')", file=sys.stderr)
        return 2
    if target.suffix == ".gif":
        draw_gif(recording, target)
    else:
        draw_strip(recording, target, frames)
    print(target)
    return 0
