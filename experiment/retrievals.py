"""Which retrievals the running system made in which trial, heard over zenoh.

The runner's own session subscribes to every robot's retrievals (``decision/retrieval``, a
:class:`~cross.messages.Retrieved` on the ticks that make one, not every intent of every tick)
and to the referee. A retrieval is identified by (team, robot, tick). The referee says which
trial is playing from which tick on (ticks count on across the trials of a launch), which places
every retrieval in its trial.

With ``capture``, the ledger also hears the simulator's truth and keeps, for each adopted
retrieval of a case (a moment of decision), the scene as it really was at that tick
(:mod:`experiment.capture` turns them into situations).

The zenoh callbacks only put samples on a queue; decoding and bookkeeping happen in
:meth:`RetrievalLedger.drain`, on the runner's thread.
"""

from __future__ import annotations

import bisect
import queue
from dataclasses import dataclass, field

import zenoh

from cross import keys
from cross.codec import Decoder
from cross.messages import Referee, Retrieved, Truth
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


@dataclass
class RetrievalLedger:
    """Retrievals by trial, fed from the samples the subscriptions queued."""

    inbox: "queue.SimpleQueue[tuple[str, bytes, str]]" = field(default_factory=queue.SimpleQueue)
    decoder: Decoder = field(default_factory=Decoder)
    # Sorted first ticks of the trials seen playing, and the trial each one starts.
    _starts: list[int] = field(default_factory=list)
    _trial_at: dict[int, int] = field(default_factory=dict)
    _seen_trials: set[int] = field(default_factory=set)
    _made: dict[tuple[str, str], dict[int, Retrieval]] = field(default_factory=dict)
    capture: bool = False
    _truths: dict[int, Truth] = field(default_factory=dict)
    _waiting: list[tuple[int, str, int, str]] = field(default_factory=list)
    _decisions: list[Decision] = field(default_factory=list)

    def subscribe(self, session: zenoh.Session) -> list[zenoh.Subscriber]:
        """Declare the subscriptions; keep the returned subscribers alive while collecting."""
        def hand_off(sample: zenoh.Sample) -> None:
            self.inbox.put((str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)))

        keys_heard = [RETRIEVALS, keys.SIM_REFEREE] + ([keys.SIM_TRUTH] if self.capture else [])
        return [session.declare_subscriber(key, hand_off) for key in keys_heard]

    def drain(self) -> None:
        """Take in every queued sample."""
        while True:
            try:
                key, payload, encoding = self.inbox.get_nowait()
            except queue.Empty:
                return
            if key == keys.SIM_REFEREE:
                ref = self.decoder.decode(key, payload, Referee, encoding)
                if ref is not None and ref.state == "playing" and ref.trial not in self._seen_trials:
                    self._seen_trials.add(ref.trial)
                    bisect.insort(self._starts, ref.tick)
                    self._trial_at[ref.tick] = ref.trial
                continue
            if key == keys.SIM_TRUTH:
                truth = self.decoder.decode(key, payload, Truth, encoding)
                if truth is not None:
                    self._truths[truth.tick] = truth
                    while len(self._truths) > _TRUTHS_KEPT:
                        del self._truths[next(iter(self._truths))]
                    self._match_truths()
                continue
            retrieved = self.decoder.decode(key, payload, Retrieved, encoding)
            # A record of no time is a strategy's note that it had nothing to retrieve with
            # (e.g. the metric method seeing no teammate), not a retrieval.
            if retrieved is None or retrieved.record.time_us <= 0:
                continue
            record = retrieved.record
            _, team, robot, *_ = key.split("/")
            made = self._made.setdefault((team, robot), {})
            made[retrieved.tick] = Retrieval(time_us=record.time_us, case=record.case, cpu_us=record.cpu_us,
                                             adopted=record.adopted, robot=f"{team}/{robot}")
            if self.capture and record.adopted and not record.fallback:
                self._waiting.append((retrieved.tick, team, int(robot), record.case))
                self._match_truths()

    def _match_truths(self) -> None:
        """Give each waiting decision the truth of its tick, once it is in."""
        still = []
        for tick, team, robot, case in self._waiting:
            truth = self._truths.get(tick)
            if truth is None:
                still.append((tick, team, robot, case))
            else:
                self._decisions.append(Decision(tick, team, robot, case, truth))
        self._waiting = still

    def take_decisions(self, trial: int) -> list[Decision]:
        """The captured decisions of ``trial`` in tick order, forgotten once taken."""
        mine = [d for d in self._decisions if self.trial_of(d.tick) == trial]
        self._decisions = [d for d in self._decisions if self.trial_of(d.tick) != trial]
        return sorted(mine, key=lambda d: (d.tick, d.team, d.robot))

    def trial_of(self, tick: int) -> int | None:
        """The trial playing at ``tick``, if the referee said so."""
        i = bisect.bisect_right(self._starts, tick)
        return self._trial_at[self._starts[i - 1]] if i else None

    def take(self, trial: int) -> list[Retrieval]:
        """The retrievals of ``trial`` in tick order (then by robot), forgotten once taken."""
        found: list[tuple[int, tuple[str, str], Retrieval]] = []
        for robot, made in self._made.items():
            for tick in [t for t in made if self.trial_of(t) == trial]:
                found.append((tick, robot, made.pop(tick)))
        return [r for _, _, r in sorted(found, key=lambda x: (x[0], x[1]))]

    def has_started(self, trial: int) -> bool:
        return trial in self._seen_trials
