"""``make run``'s grid replays as frozen: 4 trials of every strategy on every packaged scene, through
``cross experiment`` (single-process launches, each playing its cell's trials one after another),
end as they did when the file was written (commit ``8cda00c``, which made localization's
adaptive particle count the default; they are the perception study's clean trials 0-3): same
outcome, same time, same retrieved cases. ``tests/processes/test_frozen_trials.py`` replays trial
0 of each cell with the fixed count, as frozen at the baseline; this one also catches what passes
from one trial of a launch to the next.

A change that alters play on purpose regenerates the file, and says so in its commit:
``cross experiment --trials 4 --single-process --out R`` writes the records it is made from.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from experiment.results import load_records

FROZEN = Path(__file__).parent / "data" / "frozen_launch_trials.jsonl"
MATCH = Path(__file__).parents[2] / "compose" / "match.toml"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_make_runs_grid_replays_as_frozen(tmp_path):
    frozen = {(r["scenario"], r["strategy"], r["trial"]): r for r in map(json.loads, FROZEN.read_text().splitlines())}
    done = subprocess.run([sys.executable, "-m", "experiment", "--compose", str(MATCH), "--trials", "4", "--single-process",
                           "--jobs", "2", "--no-plots", "--out", str(tmp_path)], capture_output=True, text=True, timeout=850)
    assert done.returncode == 0, done.stderr[-2000:]
    played = {(r.scenario, r.strategy, r.trial): r for r in load_records(tmp_path)}
    assert played.keys() == frozen.keys()
    parted = [key for key, r in played.items()
              if (r.outcome, r.t_outcome_s, [x.case for x in r.retrievals])
              != (frozen[key]["outcome"], frozen[key]["t_outcome_s"], frozen[key]["cases"])]
    assert not parted, f"{len(parted)} of {len(frozen)} trials play otherwise than frozen, e.g. {parted[:5]}"
