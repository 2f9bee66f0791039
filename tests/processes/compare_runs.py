"""Whether two result folders of ``cross experiment`` played the same trials alike: per trial of
both (scene with its profile and roles, strategy, noise, case base, seed, trial), the outcome, its
time and the retrieved cases, as docs/performance.md compares a study played at two commits.

    .venv/bin/python tests/processes/compare_runs.py BEFORE_FOLDER NOW_FOLDER

Prints JSON: how many trials each holds, how many both do, how many of those differ, and the
first differing ones.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from experiment.results import TrialRecord, load_records  # noqa: E402


def _key(r: TrialRecord) -> tuple:
    return r.perception, r.roles, r.scenario, r.strategy, r.vision_noise, r.casebase_size, r.seed, r.trial


def _played(r: TrialRecord) -> tuple:
    return r.outcome, r.t_outcome_s, [(x.case, x.adopted, x.robot) for x in r.retrievals]


def main() -> int:
    if len(sys.argv) != 3 or not all(Path(p).is_dir() for p in sys.argv[1:]):
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    before, now = ({_key(r): _played(r) for r in load_records(p)} for p in sys.argv[1:])
    both = [k for k in now if k in before]
    differ = [k for k in both if before[k] != now[k]]
    print(json.dumps({
        "before": len(before), "now": len(now), "compared": len(both), "differ": len(differ),
        "outcome_differs": sum(before[k][0] != now[k][0] for k in differ),
        "cases_differ": sum(before[k][2] != now[k][2] for k in differ),
        "first": [{"trial": list(k), "before": before[k][:2], "now": now[k][:2]} for k in differ[:10]],
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
