"""The bridge process: plays trials of a scenario and talks to the robots' roles over zenoh.

The simulator's messages are :mod:`sim_bridge.transport`'s, the trials' beat is
:mod:`sim_bridge.trial_runner`'s, the settings :mod:`sim_bridge.settings`'s, and a launch's
progress :mod:`sim_bridge.progress`'s. After the trials the process has printed one JSON line per
trial on stdout and exits 0. SIGINT/SIGTERM abort the running trial (the referee says
``aborted``), close the session and exit 0. With ``--units-json`` (a single-process launch) the
robots' roles run inside this process on its bus, as :mod:`cross.multirole` would run them: same
keys, same steps, messages handed over directly. User errors print one ``error:`` line and exit 2::

    python -m sim_bridge.bridge --scenario midfield --seed 1 --trials 10 --mode lockstep \\
        --absent red/1 --vision-noise 1.5 --record-dir runs/truth --tag strategy=qcbr
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Sequence

import msgspec

from cross import keys
from cross.bus import Bus
from cross.config import ConfigError, session_config
from cross.multirole import Unit, build
from cross.node import NodeLoop
from cross.role_process import leave_process
from cross.session import open_session
from cross.shutdown import Shutdown
from sim_bridge.progress import progress_path
from sim_bridge.results_stream import take_stdout_for_results
from sim_bridge.scenario import ScenarioError
from sim_bridge.settings import UsageError, build_parser, parse_options
from sim_bridge.transport import Bridge
from sim_bridge.trial_runner import TrialRunner


def _units(text: str) -> list[Unit]:
    try:
        return msgspec.json.decode(text, type=list[Unit])
    except (msgspec.DecodeError, msgspec.ValidationError) as error:
        raise UsageError(f"--units-json: {error}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """The bridge process (it takes file descriptor 1 over); returns the exit code."""
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    args = build_parser().parse_args(argv)
    results = take_stdout_for_results()
    try:
        options = parse_options(args)
        units = _units(args.units_json)
        cfg = session_config(args, metadata={"role": "bridge"})
        robots = [p.key for p in options.scenario.robots if p.key not in options.absent]
        roles = build(units)
        shutdown = Shutdown().install()
        with open_session(cfg) as session:
            # Hosting the roles (a single-process launch gives it every one), nothing of the
            # lockstep chain crosses the wire: what goes out is observers' copies, which zenoh
            # may batch (cross.bus.Bus.express); a role left outside would only wait longer.
            loop = NodeLoop(Bus(session, options.settings.mode, express=not roles), roles)
            bridge = Bridge(loop, robots, options.settings.mode)
            shutdown.on_request(bridge.wake)
            TrialRunner(options, bridge, shutdown, results).run(progress_path())
    except (ScenarioError, UsageError, ConfigError, keys.KeyChunkError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    finally:
        with contextlib.suppress(BrokenPipeError):
            results.close()
    return 0


if __name__ == "__main__":
    # Its session closed, the process ends at once: the interpreter's teardown of what it hosted
    # (every role of a single-process launch, case bases of thousands) can outlast the manager's
    # grace for a dropped liveliness token, which then takes the ending for a partition and
    # starts the bridge again.
    leave_process(main())
