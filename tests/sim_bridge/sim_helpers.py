"""Helpers of the simulator's tests (imported by name: pytest puts this folder on sys.path)."""

from __future__ import annotations


def scenario_toml(robots: list[tuple[str, int, float, float, float]], ball: tuple[float, float],
                  time_limit_s: float = 30.0, perturbation: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """The TOML text of a scenario with these robots (team, number, x, y, theta) and ball."""
    lines = [
        'name = "test"', f"time_limit_s = {time_limit_s}",
        "[ball]", f"x_m = {ball[0]}", f"y_m = {ball[1]}",
        "[perturbation]", f"position_m = {perturbation[0]}", f"heading_rad = {perturbation[1]}",
        f"ball_m = {perturbation[2]}",
    ]
    for team, number, x, y, theta in robots:
        lines += ["[[robots]]", f'team = "{team}"', f"robot = {number}", f"x_m = {x}", f"y_m = {y}",
                  f"theta_rad = {theta}"]
    return "\n".join(lines) + "\n"


def play(trial, ticks: int, policy=None) -> list:
    """Reset ``trial`` and play up to ``ticks`` ticks (fewer if it ends) with ``policy(camera) ->
    Command`` for every robot (default: the stand-in chase); returns every observation."""
    from sim_bridge.standin import chase

    policy = policy or chase
    observations = [trial.reset()]
    for _ in range(ticks):
        if trial.outcome is not None:
            break
        last = observations[-1]
        commands = {key: policy(camera) for key, camera in last.cameras.items()}
        observations.append(trial.step(commands, {}))
    return observations


def truth_hash(observations) -> str:
    """A digest of the truth stream and of every sensor message (all bits of every float)."""
    import hashlib

    import msgspec

    digest = hashlib.sha256()
    for obs in observations:
        for message in (obs.truth, obs.referee, *obs.cameras.values(), *obs.imus.values(), *obs.odometries.values()):
            digest.update(msgspec.msgpack.encode(_as_frozen(message)))
    return digest.hexdigest()


def _as_frozen(message):
    """The message as the digests were frozen: without the sensors' ``referee_tick``, added since
    (the bridge sets it; a trial alone leaves it at -1). A Struct encodes as the map of its
    fields in order, so the dict without that key encodes to the frozen bytes."""
    import msgspec

    if "referee_tick" not in message.__struct_fields__:
        return message
    fields = msgspec.structs.asdict(message)
    assert fields.pop("referee_tick") == -1, "a trial alone names no referee"
    return fields
