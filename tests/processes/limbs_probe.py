"""What the humanoids' visual limbs cost the simulator, and whether play needs them: a probe for a
change that is not made (docs/performance.md, "Where the rest goes").

    .venv/bin/python tests/processes/limbs_probe.py frozen          # the frozen trials, limbless
    .venv/bin/python tests/processes/limbs_probe.py chain [chain_bench.py's options]

Each humanoid is a fixed-base multi-body whose limbs (``sim_bridge.humanoid.LINKS``) have mass
but no collision shape, posed every tick by ``Trial._pose_joints`` for looks alone: no camera
image is ever rendered. The probe builds them without limbs and poses no joints, then either
replays ``tests/processes/test_frozen_trials.py``'s trials (the fixed particle count, as frozen)
and prints how many end as frozen, or runs :mod:`chain_bench` (instruction counts: under
``PYTHONHASHSEED=0 valgrind --tool=callgrind`` with ``--steady``, as chain_bench's own).
"""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def limbless() -> None:
    import sim_bridge.humanoid as humanoid
    from sim_bridge.trial import Trial

    humanoid.LINKS = ()
    Trial._pose_joints = lambda self, robot: None


def frozen() -> dict:
    from frozen_play import FROZEN, play_frozen

    parted = [f"{f['scenario']}-{f['strategy']}" for f in FROZEN
              if play_frozen(f) != (f["outcome"], f["t_outcome_s"], f["cases"])]
    return {"trials": len(FROZEN), "as_frozen": len(FROZEN) - len(parted), "parted": parted}


def main() -> None:
    if len(sys.argv) < 2 or sys.argv[1] not in ("frozen", "chain"):
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        sys.exit(2)
    what, sys.argv = sys.argv[1], [str(HERE / "chain_bench.py"), *sys.argv[2:]]
    limbless()
    if what == "frozen":
        print(json.dumps(frozen()))
    else:
        runpy.run_path(sys.argv[0], run_name="__main__")


if __name__ == "__main__":
    main()
