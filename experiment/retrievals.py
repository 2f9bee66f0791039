"""Which retrievals the running system made in which trial, heard over zenoh.

The runner's own session subscribes to every robot's retrievals (``decision/retrieval``, a
:class:`~cross.messages.Retrieved` on the ticks that make one, not every intent of every tick).
A retrieval is identified by (team, robot, tick) (ticks count on across the trials of a launch)
and carries the trial its tick's referee named, which places it in its trial. The ledger does not
hear the referee: that is a message every tick, which a single-process launch would otherwise
encode and send to the runner for nothing else.

With ``capture``, the ledger also hears the simulator's truth and keeps, for each adopted
retrieval of a case (a moment of decision), the scene as it really was at that tick
(:mod:`experiment.capture` turns them into situations).

The zenoh callbacks only put samples on a queue; decoding and bookkeeping happen in
:meth:`RetrievalLedger.drain`, on the runner's thread.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass, field

import zenoh

from cross import keys
from cross.codec import Decoder
from cross.messages import Retrieved, Truth
from experiment.results import Retrieval

RETRIEVALS = keys.data_pattern(role="decision", topic="retrieval")
_TRUTHS_KEPT = 400  # ticks of truth kept for a decision whose intent comes after it


@dataclass(frozen=True)
class Decision:
    """An adopted retrieval of a case, and the truth of its tick."""

    tick: int
    team: str
    robot: int
    case: str
    truth: Truth
    trial: int = 0


@dataclass
class RetrievalLedger:
    """Retrievals by trial, fed from the samples the subscriptions queued."""

    inbox: "queue.SimpleQueue[tuple[str, bytes, str]]" = field(default_factory=queue.SimpleQueue)
    decoder: Decoder = field(default_factory=Decoder)
    trials: range | None = None  # the trials the launch plays: a retrieval of another is refused
    refused: int = 0  # retrievals that decoded but named a trial outside ``trials``
    _latest_trial: int = -1  # the latest trial any robot's retrieval (or note of none) was made in
    _made: dict[tuple[str, str], dict[int, tuple[int, Retrieval]]] = field(default_factory=dict)
    capture: bool = False
    _truths: dict[int, Truth] = field(default_factory=dict)
    _waiting: list[tuple[int, int, str, int, str]] = field(default_factory=list)
    _decisions: list[Decision] = field(default_factory=list)

    def subscribe(self, session: zenoh.Session) -> list[zenoh.Subscriber]:
        """Declare the subscriptions; keep the returned subscribers alive while collecting."""
        def hand_off(sample: zenoh.Sample) -> None:
            self.inbox.put((str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)))

        keys_heard = [RETRIEVALS] + ([keys.SIM_TRUTH] if self.capture else [])
        return [session.declare_subscriber(key, hand_off) for key in keys_heard]

    def drain(self) -> None:
        """Take in every queued sample."""
        while True:
            try:
                key, payload, encoding = self.inbox.get_nowait()
            except queue.Empty:
                return
            if key == keys.SIM_TRUTH:
                truth = self.decoder.decode(key, payload, Truth, encoding)
                if truth is not None:
                    self._truths[truth.tick] = truth
                    while len(self._truths) > _TRUTHS_KEPT:
                        del self._truths[next(iter(self._truths))]
                    self._match_truths()
                continue
            retrieved = self.decoder.decode(key, payload, Retrieved, encoding)
            if retrieved is None:
                continue
            if self.trials is not None and retrieved.trial not in self.trials:
                self.refused += 1
                continue
            self._latest_trial = max(self._latest_trial, retrieved.trial)
            # A record of no time is a strategy's note that it had nothing to retrieve with
            # (e.g. the metric method seeing no teammate), not a retrieval.
            record = retrieved.record
            if record.time_us <= 0:
                continue
            _, team, robot, *_ = key.split("/")
            made = self._made.setdefault((team, robot), {})
            made[retrieved.tick] = retrieved.trial, Retrieval(
                time_us=record.time_us, case=record.case, cpu_us=record.cpu_us, adopted=record.adopted,
                robot=f"{team}/{robot}")
            if self.capture and record.adopted and not record.fallback:
                self._waiting.append((retrieved.tick, retrieved.trial, team, int(robot), record.case))
                self._match_truths()

    def _match_truths(self) -> None:
        """Give each waiting decision the truth of its tick, once it is in."""
        still = []
        for tick, trial, team, robot, case in self._waiting:
            truth = self._truths.get(tick)
            if truth is None:
                still.append((tick, trial, team, robot, case))
            else:
                self._decisions.append(Decision(tick, team, robot, case, truth, trial))
        self._waiting = still

    def take_decisions(self, trial: int) -> list[Decision]:
        """The captured decisions of ``trial`` in tick order, forgotten once taken."""
        mine = [d for d in self._decisions if d.trial == trial]
        self._decisions = [d for d in self._decisions if d.trial != trial]
        return sorted(mine, key=lambda d: (d.tick, d.team, d.robot))

    def take(self, trial: int) -> list[Retrieval]:
        """The retrievals of ``trial`` in tick order (then by robot), forgotten once taken."""
        found: list[tuple[int, tuple[str, str], Retrieval]] = []
        for robot, made in self._made.items():
            for tick in [t for t, (of, _) in made.items() if of == trial]:
                found.append((tick, robot, made.pop(tick)[1]))
        return [r for _, _, r in sorted(found, key=lambda x: (x[0], x[1]))]

    def has_started(self, trial: int) -> bool:
        """Whether a robot has made a retrieval in ``trial`` or a later one (so, over one link, every
        retrieval of the trials before it is in)."""
        return self._latest_trial >= trial
