"""A strategy cell of ``cross experiment --strategies``: a strategy's name, its parameters, and
the parameters of the blue robots' other roles (``qcbr:frame=body:localization.robust=true``)."""

from __future__ import annotations

ROLE_PARAM_ROLES = ("vision", "localization", "planning", "control", "communication")
#: Keys of a cell that are the blue team entry's own parameters rather than its strategy's: the
#: decision role's learning in play (``qcbr:learning.folder=DIR:learning.frozen=true``).
TEAM_PARAMS = ("learning",)


def parse_strategy(spec: str) -> tuple[str, dict]:
    """A strategy cell's name and its parameters: ``qcbr:frame=body:commit=false`` is ``qcbr``
    with ``frame = "body"`` and ``commit = false`` (values read as TOML where they parse, else
    as text, like ``cross launch --set``), so an ablation is one more name in ``--strategies``.
    A key ``ROLE.NAME`` (``qcbr:localization.robust=true``) is a parameter of the blue team's
    role ROLE instead (see :func:`role_params_of`)."""
    from cross.compose import toml_value

    name, *settings = spec.split(":")
    params = {}
    for item in settings:
        key, sep, value = item.partition("=")
        if not (sep and key):
            raise ValueError(f"{spec!r}: expected NAME:KEY=VALUE[:KEY=VALUE...], got {item!r}")
        params[key] = toml_value(value)
    return name, params


def role_params_of(params: dict) -> tuple[dict, dict[str, dict]]:
    """The strategy's own parameters, and the other roles' (``{role: {name: value}}``) among a
    cell's ``params`` (the team entry's, :func:`team_params_of`, left out)."""
    own, roles = {}, {}
    for key, value in params.items():
        role, dot, name = key.partition(".")
        if dot and role in ROLE_PARAM_ROLES:
            roles.setdefault(role, {})[name] = value
        elif not (dot and role in TEAM_PARAMS):
            own[key] = value
    return own, roles


def team_params_of(params: dict) -> dict[str, dict]:
    """The team entry's own parameters among a cell's ``params`` (``{"learning": {"folder": ...}}``)."""
    team: dict[str, dict] = {}
    for key, value in params.items():
        group, dot, name = key.partition(".")
        if dot and group in TEAM_PARAMS:
            team.setdefault(group, {})[name] = value
    return team
