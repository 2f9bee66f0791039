"""The training schedule of ``cross experiment --learn``: chunks, snapshots, what is evaluated."""

from pathlib import Path

from hypothesis import given, strategies as st

from experiment import learn
from experiment.run import Plan


@given(st.lists(st.sampled_from(["midfield", "wing", "a", "b"]), min_size=1, max_size=3, unique=True),
       st.integers(1, 400), st.integers(1, 60))
def test_the_chunks_play_each_training_trial_once_scenes_in_turn(scenes, trials, every):
    chunks = learn.schedule(scenes, trials, every)
    assert chunks[-1][1] == trials
    assert [after for _, after in chunks] == sorted({after for _, after in chunks})  # strictly growing
    played = [(c.scenario, t) for c, _ in chunks for t in c.trials]
    assert len(played) == trials == len(set(played))  # no trial twice
    for scene in scenes:  # a scene's trials are 0, 1, 2, ... in order
        mine = [t for s, t in played if s == scene]
        assert mine == list(range(len(mine)))
    assert [c.scenario for c, _ in chunks] == [scenes[i % len(scenes)] for i in range(len(chunks))]
    assert all(0 < len(c.trials) <= every for c, _ in chunks)


def _plan(tmp_path: Path, eval_every: int) -> learn.LearnPlan:
    ev = Plan(compose=tmp_path / "match.toml", out=tmp_path, scenarios=["midfield", "wing"], strategies=["qcbr"],
              trials=10)
    return learn.LearnPlan(evaluation=ev, trials=200, every=50, eval_every=eval_every)


def test_the_start_every_nth_and_the_last_whole_snapshot_are_evaluated(tmp_path):
    plan = _plan(tmp_path, eval_every=100)
    stream = learn.Stream(plan, "qcbr", shutdown=False, on_chunk=print)
    for done in (50, 100, 150):
        stream.snapshot(done).mkdir(parents=True)
    stream.snapshot(200).with_name("000200.partial").mkdir()  # cut short: not a snapshot
    assert stream.snapshots() == [50, 100, 150]
    assert learn.evaluated(plan, stream) == [0, 100, 150]
    cells = learn.evaluation_cells(plan, [stream])
    assert cells["qcbr"] == ("qcbr", 0)
    frozen = [c for c, (_, done) in cells.items() if done == 150]
    assert frozen == [learn.learning_cell("qcbr", stream.snapshot(150), True)]


def test_a_stream_resumes_from_its_newest_snapshot_with_nothing_of_the_chunk_under_way(tmp_path):
    plan = _plan(tmp_path, eval_every=0)
    stream = learn.Stream(plan, "qcbr", shutdown=False, on_chunk=print)
    stream.live.mkdir(parents=True)
    (stream.live / "blue-1.json").write_text("taught by trials 0..49")
    stream._take_snapshot(50)
    (stream.live / "blue-1.json").write_text("taught by trials 0..49, then part of the next chunk")
    stream._restore(stream.snapshots()[-1])
    assert (stream.live / "blue-1.json").read_text() == "taught by trials 0..49"
    stream._restore(0)
    assert list(stream.live.iterdir()) == []


def test_a_stream_with_its_own_learning_policy_starts_from_the_strategy_without_it(tmp_path):
    plan = _plan(tmp_path, eval_every=0)
    stream = learn.Stream(plan, "qcbr:threshold=0.7:learning.policy.forget_below=0.4", shutdown=False, on_chunk=print)
    stream.snapshot(200).mkdir(parents=True)
    cells = learn.evaluation_cells(plan, [stream])
    assert cells["qcbr:threshold=0.7"] == (stream.strategy, 0)
    assert learn.learning_cell(stream.strategy, stream.snapshot(200), True) in cells


def test_the_final_case_base_table_counts_what_maintenance_deleted_whatever_the_start(tmp_path):
    import msgspec

    from experiment.learning_report import final_bases
    from qcbr.casebase_io import save_learned
    from qcbr.cases import Case, CaseBase, Kick, Problem, Solution
    from qcbr.learned import learned

    one = Case(id="kept", problem=Problem(teammates=(), ball="f,c", opponents=()),
               solution=Solution(coordinator=(Kick(),), teammates=()))
    base = msgspec.structs.replace(learned(CaseBase(cases=(one,))), forgotten=3, evicted=1)
    (tmp_path / "snapshots" / "000100").mkdir(parents=True)
    save_learned(base, str(tmp_path / "snapshots" / "000100" / "blue-1.json"))
    (row,) = final_bases({"qcbr": tmp_path})
    assert (row["robot"], row["training_trials"], row["cases"], row["authored"], row["forgotten"]) == ("blue-1", 100, 1, 1, 4)


def test_the_final_case_base_utilities_weigh_a_shot_as_the_stream_does(tmp_path):
    from experiment.learning_report import final_bases
    from qcbr.casebase_io import save_learned
    from qcbr.cases import Case, CaseBase, Kick, Problem, Solution
    from qcbr.learned import credit, learned

    one = Case(id="shooter", problem=Problem(teammates=(), ball="f,c", opponents=()),
               solution=Solution(coordinator=(Kick(),), teammates=()))
    base = learned(CaseBase(cases=(one,)))
    for _ in range(10):
        base = credit(base, "shooter", "shot")
    (tmp_path / "snapshots" / "000100").mkdir(parents=True)
    save_learned(base, str(tmp_path / "snapshots" / "000100" / "blue-1.json"))
    (half,) = final_bases({"qcbr": tmp_path})
    (goals,) = final_bases({"qcbr:learning.policy.shot_weight=0": tmp_path})
    assert half["utility_q"][1] > 0.2 and goals["utility_q"] == [0.0, 0.0, 0.0]
