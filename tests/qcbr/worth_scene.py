"""The scene the worth tests share: one problem, an exact and a near case that both kick, two
scene contexts, and a helper that credits a run of outcomes."""

from qcbr.cases import Case, CaseBase, Kick, Problem, Solution, Wait, WalkTo
from qcbr.learned import credit

KICK = Solution(coordinator=(WalkTo(target="ball"), Kick()), teammates=((Wait(),),))
PROBLEM = Problem(teammates=("l,f",), ball="f,c", opponents=("rf,f",))
CB = CaseBase(cases=(Case(id="exact", problem=PROBLEM, solution=KICK),
                     Case(id="near", problem=Problem(teammates=("lf,f",), ball="f,c", opponents=("rf,f",)),
                          solution=KICK)))
MID, WING = "ball f,c goal f,ft mates l,f", "ball f,c goal rf,ft mates l,f"


def played(base, case_id, outcomes, context=None):
    """``base`` with one play of ``case_id`` credited per outcome, in ``context``."""
    for outcome in outcomes:
        base = credit(base, case_id, outcome, context)
    return base
