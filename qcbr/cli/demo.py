"""``qcbr demo``: a short retrieval walk-through — the paper's Fig. 6, a generated case base, speed.

Finishes in a few seconds and explains itself; ``make run`` runs it until the whole system exists.
"""

from __future__ import annotations

import argparse

import numpy as np

from qcbr.benchmarks.retrieval import interleaved_median_ms
from qcbr.cases import Case, CaseBase, Kick, Pass, Problem, Solution, Turn, Wait, WalkTo
from qcbr.generate import generate_casebase, random_scenes
from qcbr.metric import MetricRetriever
from qcbr.retrieval import Retriever
from qcbr.similarity import score

#: The new problem of the paper's Fig. 6: ball f,vc; teammate l,f; opponents l,c and rf,f.
FIG6_PROBLEM = Problem(teammates=("l,f",), ball="f,vc", opponents=("l,c", "rf,f"))


def _case(case_id: str, teammate: str, ball: str, opponents: tuple[str, str], plan: Solution) -> Case:
    return Case(id=case_id, problem=Problem(teammates=(teammate,), ball=ball, opponents=opponents),
                solution=plan)


_KICK = Solution(coordinator=(WalkTo(target="ball"), Kick(target="goal")),
                 teammates=((Turn(target="ball"), Wait()),))
_PASS = Solution(coordinator=(WalkTo(target="ball"), Pass(to="teammate1")),
                 teammates=((Turn(target="ball"), Wait(), Kick(target="goal")),))
#: Three stored cases with the paper's numbers against FIG6_PROBLEM (the figure's drawings are
#: lost; these positions reproduce them): case 1 DistQ 6, SimQ 0.8125, CostQ 1; case 2 DistQ 0,
#: SimQ 1, CostQ 0; case 3 DistQ 2, SimQ 0.9375, CostQ 0.
FIG6_CASES = CaseBase(cases=(
    _case("case1", "lf,f", "f,m", ("lb,c", "r,vf"), _PASS),
    _case("case2", "l,f", "f,vc", ("l,c", "rf,f"), _KICK),
    _case("case3", "l,f", "f,c", ("l,c", "rf,vf"), _KICK),
))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="a few-second walk-through of Q-CBR retrieval")
    p.add_argument("--size", type=int, default=10000,
                   help="cases in the speed comparison (default %(default)s)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    say = print
    say("Q-CBR retrieval demo\n")
    say("1. The worked example of the paper (Fig. 6)")
    p = FIG6_PROBLEM
    say(f"   problem: ball {p.ball}, teammate {p.teammates[0]}, opponents {', '.join(p.opponents)}")
    for case in FIG6_CASES.cases:
        s = score(p, case.problem)
        q = case.problem
        say(f"   {case.id}: ball {q.ball}, teammate {q.teammates[0]}, opponents "
            f"{', '.join(q.opponents)} -> DistQ {s.dist}, SimQ {s.sim:.4f}, CostQ {s.cost}")
    first = Retriever(FIG6_CASES).retrieve(p)
    without2 = Retriever(CaseBase(cases=(FIG6_CASES.cases[0], FIG6_CASES.cases[2]))).retrieve(p)
    say(f"   retrieved: {first.case.id} (SimQ = 1 returns at once); without case2: "
        f"{without2.case.id} (lowest CostQ among SimQ > 0.75)\n")

    rng = np.random.default_rng(args.seed)
    cb = generate_casebase(2000, rng)
    retriever = Retriever(cb)
    say("2. A generated case base of 2000 cases (1 teammate, the ball, 2 opponents), three queries")
    for problem, _ in random_scenes(3, np.random.default_rng([args.seed, 1])):
        r = retriever.retrieve(problem)
        seen = (f"ball {problem.ball}, teammate {problem.teammates[0]}, "
                f"opponents {', '.join(problem.opponents)}")
        if r.fallback:
            say(f"   {seen}: no case above the threshold -> reactive case")
        else:
            acts = ", ".join(a.__struct_config__.tag for a in r.case.solution.coordinator)
            say(f"   {seen}: {r.case.id} (SimQ {r.sim:.4f}, CostQ {r.cost}; coordinator: {acts}; "
                f"{len(r.ranking)} ranked)")

    say(f"\n3. Speed on {args.size} cases, median per query over 100 queries")
    big = generate_casebase(args.size, np.random.default_rng([args.seed, 2]))
    qcbr, metric = Retriever(big), MetricRetriever(big)
    scenes = random_scenes(100, np.random.default_rng([args.seed, 3]))
    q_ms, m_ms = interleaved_median_ms(qcbr.retrieve, metric.retrieve, scenes)
    say(f"   Q-CBR {q_ms:.3f} ms, metric CBR (Ros et al.) {m_ms:.3f} ms: "
        f"Q-CBR is {m_ms / q_ms:.1f}x faster (the paper reports about 3x)")
    say(f"   Q-CBR packs a case into {qcbr.nbytes / len(big):.1f} bytes of retrieval memory")
    say("\nMore: qcbr retrieve --help, qcbr casebase --help, qcbr bench retrieval --json")
    return 0

