"""Which retrievals the running system made in which trial, heard over zenoh.

The runner's own session subscribes to every robot's intent and to the referee. An intent carries
a :class:`~cross.messages.RetrievalRecord` only on the tick its retrieval was made, so a retrieval
is identified by (team, robot, tick). The referee says which trial is playing from which tick on
(ticks count on across the trials of a launch), which places every retrieval in its trial.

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
from cross.messages import Intent, Referee
from sim_bridge.experiment.results import Retrieval

INTENTS = "cross/*/*/decision/intent"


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

    def subscribe(self, session: zenoh.Session) -> list[zenoh.Subscriber]:
        """Declare the subscriptions; keep the returned subscribers alive while collecting."""
        def hand_off(sample: zenoh.Sample) -> None:
            self.inbox.put((str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)))

        return [session.declare_subscriber(INTENTS, hand_off),
                session.declare_subscriber(keys.SIM_REFEREE, hand_off)]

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
            intent = self.decoder.decode(key, payload, Intent, encoding)
            # A record of no time is a strategy's note that it had nothing to retrieve with
            # (e.g. the metric method seeing no teammate), not a retrieval.
            if intent is None or intent.retrieval is None or intent.retrieval.time_us <= 0:
                continue
            _, team, robot, *_ = key.split("/")
            made = self._made.setdefault((team, robot), {})
            made[intent.tick] = Retrieval(time_us=intent.retrieval.time_us, case=intent.retrieval.case,
                                          cpu_us=intent.retrieval.cpu_us, adopted=intent.retrieval.adopted)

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
