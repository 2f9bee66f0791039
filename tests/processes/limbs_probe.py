"""Whether play needs the humanoids' visual limbs (``sim.limbs``, :mod:`sim_bridge.humanoid`): the
frozen trials played without them, and how many end as frozen (docs/performance.md).

    .venv/bin/python tests/processes/limbs_probe.py

What they cost: ``tests/processes/chain_bench.py`` with and without ``--limbs`` (instruction
counts under ``PYTHONHASHSEED=0 valgrind --tool=callgrind`` with ``--steady``, as its own).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    from frozen_play import FROZEN, play_frozen

    parted = [f"{f['scenario']}-{f['strategy']}" for f in FROZEN
              if play_frozen(f, limbs=False) != (f["outcome"], f["t_outcome_s"], f["cases"])]
    print(json.dumps({"trials": len(FROZEN), "as_frozen": len(FROZEN) - len(parted), "parted": parted}))


if __name__ == "__main__":
    main()
