"""cProfile for the simulator's process of a launch, for ``tests/processes/launch_cost.py --profile``.

On the ``PYTHONPATH`` of a launch with ``CROSS_PROFILE_DIR`` set, every Python process imports
this at start-up; only the bridge (``-m sim_bridge.bridge``) profiles, and writes
``CROSS_PROFILE_DIR/bridge-<pid>.prof`` as it exits.
"""

import os
import sys

if os.environ.get("CROSS_PROFILE_DIR") and "sim_bridge.bridge" in sys.orig_argv:
    import atexit
    import cProfile

    import time

    # CROSS_PROFILE_TIMER=thread: the profiled thread's CPU time, not the wall clock (waits cost nothing)
    _profile = cProfile.Profile(time.thread_time) if os.environ.get("CROSS_PROFILE_TIMER") == "thread" \
        else cProfile.Profile()
    _out = os.path.join(os.environ["CROSS_PROFILE_DIR"], f"bridge-{os.getpid()}.prof")
    def _dump() -> None:
        _profile.disable()
        _profile.dump_stats(_out)

    atexit.register(_dump)
    # The bridge ends through os._exit once its session is closed (cross.role_process.leave_process),
    # which runs no atexit handler: the profile is written on the way out there too.
    _leave = os._exit

    def _exit(code: int) -> None:
        _dump()
        _leave(code)

    os._exit = _exit
    _profile.enable()
