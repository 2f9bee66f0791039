"""The typed messages that travel between roles, robots and the simulator (contract).

Every message is a ``msgspec.Struct`` encoded as MessagePack, sent with the zenoh encoding
``application/msgpack`` and the schema ``<Type>/<version>`` (see :func:`schema_of`). Every message
carries ``tick`` (the simulation step it derives from, or -1) and ``stamp_ns`` (wall clock of the
sender, nanoseconds). Units are SI and stated in field names where not obvious; angles are radians,
counter-clockwise positive; frames are named in the docstrings:

- *field frame*: origin at the centre spot, +x towards the opponent goal of the blue team,
  +y to the left of +x (the red team attacks -x).
- *robot frame*: origin at the robot's torso projected on the ground, +x forward, +y left.
- *camera frame*: like the robot frame but turned by the head pan angle.
- *odometry frame*: where the robot believed it started; drifts away from the field frame.

To evolve a message, add fields with defaults (old readers ignore them); bump ``VERSION`` only for
an incompatible change.
"""

from __future__ import annotations

from typing import ClassVar, Literal

import msgspec

from cross.actions import (  # noqa: F401 (re-exported: the actions are messages' parts)
    Action, ActionTarget, DribbleAction, FieldPoint, KickAction, PassAction, PlaceName, SearchBallAction, TurnAction,
    WaitAction, WalkToAction,
)
from cross.numbers import Distance, Finite

ENCODING = "application/msgpack"




class Message(msgspec.Struct, kw_only=True):
    """Base of every wire message."""

    VERSION: ClassVar[int] = 1
    tick: int = -1
    stamp_ns: int = 0


def schema_of(cls: type[Message]) -> str:
    """The zenoh encoding schema of a message type, ``<Type>/<version>``."""
    return f"{cls.__name__}/{cls.VERSION}"


# --- simulator -> robot -------------------------------------------------------------------------


class Clock(Message):
    """``cross/sim/clock``: one simulation tick has been published (lockstep beat)."""

    sim_time_s: Finite
    dt_s: Finite
    trial: int = 0
    mode: Literal["lockstep", "realtime"] = "lockstep"


Kind = Literal["ball", "robot", "goalpost"]


class Detection(msgspec.Struct, kw_only=True):
    """One object the camera saw, in the camera frame."""

    kind: Kind
    bearing_rad: Finite
    distance_m: Finite
    team: str = ""  # robots only: team colour
    side: int = 0  # goalposts only: +1 left post, -1 right post as seen from the field centre


class Camera(Message):
    """``cross/sim/<team>/<robot>/camera``: the detections of one camera frame."""

    head_pan_rad: Finite
    head_tilt_rad: Finite
    detections: list[Detection] = []


class Imu(Message):
    """``cross/sim/<team>/<robot>/imu``."""

    yaw_rad: Finite  # in the odometry frame (gyro-integrated)
    gyro_z_rps: Finite
    fallen: bool = False
    referee_tick: int = -1  # the simulator's newest referee by this tick (see Odometry)


class Odometry(Message):
    """``cross/sim/<team>/<robot>/odometry``: dead-reckoned pose in the odometry frame, with drift."""

    x_m: Finite
    y_m: Finite
    theta_rad: Finite
    # The tick of the newest referee the simulator published by this tick: it publishes the
    # referee when it changes, not every tick, and a role's step of this tick reads that one
    # (cross.node_inputs.RefereeInForce). -1: no simulator announces one (a robot's own driver).
    referee_tick: int = -1


class Referee(Message):
    """``cross/sim/referee``: game state and trial outcome."""

    state: Literal["initial", "playing", "finished"]
    scenario: str = ""
    seed: int = 0
    trial: int = 0
    outcome: Literal["", "goal", "out", "blocked", "timeout", "aborted"] = ""
    t_outcome_s: Finite = 0.0
    attacking_team: str = "blue"
    # Nominal kick-off placements (field frame), as a referee places robots by hand: roles may use
    # them to initialise localization at a trial's start. The actual poses are perturbed.
    placements: list["RobotState"] = []


class BallState(msgspec.Struct, kw_only=True):
    x_m: Finite
    y_m: Finite
    vx_mps: Finite = 0.0
    vy_mps: Finite = 0.0


class RobotState(msgspec.Struct, kw_only=True):
    team: str
    robot: int
    x_m: Finite
    y_m: Finite
    theta_rad: Finite
    fallen: bool = False


class Truth(Message):
    """``cross/sim/truth``: ground truth, field frame. For metrics and viewers only: no role reads it."""

    sim_time_s: Finite
    ball: BallState
    robots: list[RobotState] = []


# --- robot -> simulator -------------------------------------------------------------------------


class Head(Message):
    """``cross/<team>/<robot>/vision/head``: the wanted head angles."""

    pan_rad: Finite
    tilt_rad: Finite = 0.0


class Command(Message):
    """``cross/<team>/<robot>/control/command``: gait velocities (robot frame) and an optional kick.

    ``kick_speed_mps`` > 0 asks for a kick this tick: the ball leaves at that nominal speed towards
    ``kick_direction_rad`` (robot frame) if it is in the kick zone.
    """

    vx_mps: Finite = 0.0
    vy_mps: Finite = 0.0
    omega_rps: Finite = 0.0
    kick_speed_mps: Finite = 0.0
    kick_direction_rad: Finite = 0.0
    stand_up: bool = False


# --- between roles ------------------------------------------------------------------------------


class BallPercept(msgspec.Struct, kw_only=True):
    """The filtered ball, robot frame."""

    x_m: Finite
    y_m: Finite
    vx_mps: Finite = 0.0
    vy_mps: Finite = 0.0
    age_s: Finite = 0.0  # time since it was last seen


class RobotPercept(msgspec.Struct, kw_only=True):
    x_m: Finite
    y_m: Finite
    team: str = ""


class GoalpostPercept(msgspec.Struct, kw_only=True):
    x_m: Finite
    y_m: Finite
    side: int = 0


class Percepts(Message):
    """``cross/<team>/<robot>/vision/percepts``: what the robot sees, robot frame."""

    ball: BallPercept | None = None
    robots: list[RobotPercept] = []
    goalposts: list[GoalpostPercept] = []
    head_pan_rad: Finite = 0.0


class Pose(Message):
    """``cross/<team>/<robot>/localization/pose``: field frame estimate and its spread."""

    x_m: Finite
    y_m: Finite
    theta_rad: Finite
    spread_m: Finite = 0.0
    spread_rad: Finite = 0.0


class Assignment(msgspec.Struct, kw_only=True):
    """What a coordinator tells one executor: where to go (its own frame) and what to do."""

    robot: int
    case: str
    target: str = ""  # EOPRA_6 label in the executor's frame, e.g. "rf,ft"
    target_x_m: Finite | None = None  # field frame, for metric strategies
    target_y_m: Finite | None = None
    actions: list[Action] = []


class RetrievalRecord(msgspec.Struct, kw_only=True):
    """One retrieval and its explanation: which case, why, how long it took.

    ``time_us`` is the wall time of the call; ``cpu_us`` the deciding thread's CPU time over it
    (``CLOCK_THREAD_CPUTIME_ID``), which leaves out the other threads that ran meanwhile (zenoh's
    callbacks, other processes). 0 for a record written without it.

    The explanation: ``sim``/``dist``/``cost`` of the case (SimQ, DistQ, CostQ for Q-CBR; the
    ball similarity and the adaptation cost in metres for the metric method); ``robots`` the robot
    that plays each teammate slot of the case; the ``runner_up`` and its scores; ``fallback`` when
    no case applied (the reactive play), with ``reason`` saying why in one line; ``adopted`` when
    the retrieved play replaced the one under way; and the problem as the coordinator saw it, in
    EOPRA_6 labels (``ball``, ``teammates``, ``opponents``, in the strategy's ``frame``).
    """

    case: str
    time_us: Finite
    cpu_us: Finite = 0.0
    sim: Finite = 0.0
    cost: Finite = 0.0
    dist: Finite = 0.0
    fallback: bool = False
    adopted: bool = False
    reason: str = ""
    robots: list[int] = []
    runner_up: str = ""
    runner_up_sim: Finite = 0.0
    runner_up_cost: Finite = 0.0
    frame: str = ""
    ball: str = ""
    teammates: list[str] = []
    opponents: list[str] = []


class TeamState(Message):
    """``cross/<team>/<robot>/communication/team``: one robot's state on the team channel."""

    VERSION: ClassVar[int] = 2

    team: str
    robot: int
    x_m: Finite = 0.0
    y_m: Finite = 0.0
    theta_rad: Finite = 0.0
    ball_seen: bool = False
    ball_x_m: Finite = 0.0  # field frame
    ball_y_m: Finite = 0.0
    ball_distance_m: Distance = float("inf")
    coordinator: int = -1  # whom this robot believes coordinates
    case: str = ""
    assignments: list[Assignment] = []
    fallen: bool = False


class Intent(Message):
    """``cross/<team>/<robot>/decision/intent``: what the robot means to do now."""

    VERSION: ClassVar[int] = 2

    strategy: str
    action: Action
    coordinator: int = -1
    case: str = ""
    retrieval: RetrievalRecord | None = None
    # A coordinator's instructions to its executors, for the communication role to broadcast.
    assignments: list[Assignment] = []


class Retrieved(Message):
    """``cross/<team>/<robot>/decision/retrieval``: the retrieval of the intent of the same tick,
    published only on the ticks that make one: an observer of the decisions (the experiment's
    ledger) hears them without every intent of every tick. ``trial`` is the trial the referee of
    that tick named, which places the retrieval in its trial without the referee of every tick."""

    record: RetrievalRecord
    trial: int = 0


class Motion(Message):
    """``cross/<team>/<robot>/planning/motion``: desired body motion, robot frame."""

    vx_mps: Finite = 0.0
    vy_mps: Finite = 0.0
    omega_rps: Finite = 0.0
    kick_speed_mps: Finite = 0.0
    kick_direction_rad: Finite = 0.0


# --- supervision --------------------------------------------------------------------------------


class Heartbeat(Message):
    """``cross/<team>/<robot>/<role>/heartbeat``: liveness and counters of a node."""

    role: str
    pid: int
    inputs: int = 0
    outputs: int = 0
    decode_errors: int = 0
    steps: int = 0
    step_us_p50: Finite = 0.0
    step_us_max: Finite = 0.0
    retrievals: list[RetrievalRecord] = []
    sync_timeouts: int = 0  # steps taken without every synchronised input, after its deadline


class ProcessStatus(msgspec.Struct, kw_only=True):
    name: str
    pid: int | None
    state: Literal["starting", "running", "backoff", "stopping", "stopped", "exited", "fatal"]
    uptime_s: Finite = 0.0
    restarts: int = 0
    last_exit: int | None = None
    heartbeat_age_s: Finite | None = None
    decode_errors: int = 0  # payloads its nodes refused, over all its runs (from their heartbeats)


class Status(Message):
    """Reply of the queryable ``cross/manager/<name>/status``."""

    manager: str
    pid: int
    processes: list[ProcessStatus] = []


ALL: tuple[type[Message], ...] = (
    Clock, Camera, Imu, Odometry, Referee, Truth, Head, Command, Percepts, Pose, TeamState,
    Intent, Retrieved, Motion, Heartbeat, Status,
)
