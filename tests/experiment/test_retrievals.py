"""Retrievals heard over real zenoh sessions and placed in the trials they carry."""

import time

from cross.codec import encode, encoding_of
from cross.config import SessionConfig, free_port
from cross.keys import SIM_REFEREE
from cross.messages import Referee, RetrievalRecord, Retrieved
from cross.session import open_session
from experiment.retrievals import RetrievalLedger


def retrieved(tick, trial, time_us, case="c"):
    return Retrieved(tick=tick, trial=trial, record=RetrievalRecord(case=case, time_us=time_us))


def test_retrievals_land_in_their_trial_once_each():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    ledger = RetrievalLedger(trials=range(4, 6))
    with open_session(SessionConfig(listen=[endpoint], connect=[])) as runner, \
            open_session(SessionConfig(listen=[], connect=[endpoint])) as robot:
        subscribers = ledger.subscribe(runner)
        time.sleep(0.5)  # the subscriptions reach the publisher

        def put(key, msg):
            robot.put(key, encode(msg), encoding=encoding_of(type(msg)))

        put(SIM_REFEREE, Referee(tick=10, state="playing", trial=4))  # not heard: the retrievals say their trial
        put("cross/blue/1/decision/retrieval", retrieved(12, 4, 150.0, "first"))
        put("cross/blue/1/decision/retrieval", retrieved(12, 4, 150.0, "first"))  # republished
        put("cross/blue/1/decision/retrieval", retrieved(14, 4, 0.0, "reactive"))  # nothing retrieved
        put("cross/blue/2/decision/retrieval", retrieved(12, 4, 90.0, "other robot"))
        put("cross/blue/2/decision/retrieval", retrieved(40, 5, 0.0, "none in the second trial"))
        put("cross/blue/1/decision/retrieval", retrieved(41, 5, 70.0, "second trial"))
        put("cross/blue/1/decision/retrieval", retrieved(42, 999, 70.0, "no trial of this launch"))
        robot.put("cross/blue/1/decision/retrieval", b"\x00not msgpack")
        for _ in range(50):
            time.sleep(0.1)
            ledger.drain()
            if ledger.has_started(5) and ledger.decoder.total_errors:
                break
        time.sleep(0.3)
        ledger.drain()
        for sub in subscribers:
            sub.undeclare()
    assert [(r.case, r.time_us) for r in ledger.take(4)] == [("first", 150.0), ("other robot", 90.0)]
    assert ledger.take(4) == []  # taken once
    assert [r.case for r in ledger.take(5)] == ["second trial"]
    assert ledger.has_started(5) and not ledger.has_started(6)  # trial 999 was refused, not believed
    assert ledger.refused == 1
    assert ledger.decoder.total_errors == 1  # the broken payload; the referee was not decoded at all
