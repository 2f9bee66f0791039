"""Per-robot deployment in network namespaces, secure: the simulator host and one host per robot,
each robot's stack (compose/robot.toml) under its own manager, joined over a bridge with explicit
endpoints. A match runs to completion through the coordinator's link cut for 10 s (the other
robot elects itself within 3 s, the cut one rejoins within 3 s of the link coming back), with
100 ms delay and 20 % loss on robot 2's link through the relay (TCP: the suite's default path;
zenoh.best_effort_udp's is `faults_suite.py --udp-links`: its link-down faults recover since
cross.link_gate, and its 1.5 s bound held in four of five consecutive runs alone since
cross.link_flow, not five, so it is not asserted here: docs/operations.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from faults_suite import TCP_LOSS_STALL_BOUND_S, run_deployment

ROBOT = Path(__file__).resolve().parents[2] / "compose" / "robot.toml"


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_secure_match_across_namespaces_survives_a_cut_link_and_a_lossy_one(tmp_path):
    outcomes, ledger, skipped = run_deployment(short=True, folder=tmp_path)
    if skipped:
        pytest.skip(skipped)
    rows = {o.kind: o.row() for o in outcomes}
    for kind in ("link-down takeover", "link-down rejoin", "delay-loss tcp"):
        row = rows[kind]
        assert row["injected"] >= 1 and row["recovered"] == row["injected"], row
        # the takeover and rejoin targets, with a margin for a shared machine; the lossy TCP
        # link's silence within what retransmission can cost (faults_suite says why)
        bound = TCP_LOSS_STALL_BOUND_S + 1.0 if kind == "delay-loss tcp" else 2.0 * row["target_s"]
        assert row["max_s"] <= bound, row
    assert ledger.lost == 0 and len(ledger.counted) == ledger.requested
    assert set(ledger.counted.values()) <= {"goal", "out", "blocked", "timeout"}


def test_a_robot_stack_is_clients_of_its_own_hub_which_links_to_the_team_hub(tmp_path):
    from cross import compose, compose_processes, security

    loaded = compose.load(ROBOT, ["run.name=blue-2", "robots.blue.robots=[2]", 'zenoh.connect=["tcp/10.77.0.1:7447"]'])
    hub, node = compose.hub_session(loaded), compose.node_session(loaded)
    assert (hub.mode, hub.listen, hub.connect) == ("router", ["tcp/127.0.0.1:7447"], ["tcp/10.77.0.1:7447"])
    assert (node.mode, node.listen, node.connect) == ("client", [], ["tcp/127.0.0.1:7447"])
    assert [spec.name for spec in compose_processes.processes(loaded)][0] == "blue-2-vision"
    creds = tmp_path / "creds"
    security.make_credentials(creds, ["blue"])
    secure = compose.hub_session(compose.load(ROBOT, [f'zenoh.credentials="{creds}"']))
    assert secure.credentials == str(creds / "blue.cred"), "it joins the team hub as its team"
    assert secure.users and secure.access_control == {}, "it admits its own; the team hub judges"
