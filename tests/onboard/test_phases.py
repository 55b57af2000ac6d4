"""The agent's phase table: the only way a mission moves, and what each phase tells the mesh."""

from __future__ import annotations

import pytest

from uavfleet.core import Phase
from uavfleet.onboard.flightlog import FlightLog, read_flight_log
from uavfleet.onboard.phases import TRANSITIONS, FlightPhase, PhaseMachine, TransitionError

P = FlightPhase


def test_every_phase_is_reachable_and_only_landed_and_aborted_end_a_mission():
    assert set(TRANSITIONS) == set(FlightPhase)
    seen, todo = {P.PREFLIGHT}, [P.PREFLIGHT]
    while todo:
        for nxt in TRANSITIONS[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    assert seen == set(FlightPhase)
    assert {p for p, nxt in TRANSITIONS.items() if not nxt} == {P.LANDED, P.ABORTED}
    # Whatever happens in the air, the mission can still be aborted.
    assert all(P.ABORTED in nxt for p, nxt in TRANSITIONS.items() if nxt)


def test_the_mesh_phase_and_log_names_come_from_the_enum():
    assert P.EXPLORING.mesh == Phase.EXPLORING and P.TAKEOFF.mesh == Phase.EXPLORING
    assert {p.mesh for p in (P.RETURNING, P.LINK_LOST, P.FAILSAFE, P.LANDING)} == {Phase.RETURNING}
    assert P.LANDED.mesh == Phase.DONE
    names = [p.value for p in FlightPhase]
    assert "takeoff" in names and "link-lost" in names and "failsafe" in names
    assert P.ABORTED.value == "stopped"  # the flight log's name for an aborted mission
    assert {p for p in FlightPhase if p.airborne} == {
        P.EXPLORING,
        P.RETURNING,
        P.LINK_LOST,
        P.FAILSAFE,
        P.LANDING,
    }


def test_the_machine_refuses_what_the_table_does_not_allow_and_logs_each_change(tmp_path):
    path = tmp_path / "log.jsonl"
    with FlightLog(str(path), 0) as flog:
        m = PhaseMachine(flog)
        assert m.phase is P.PREFLIGHT
        with pytest.raises(TransitionError, match="preflight to exploring"):
            m.to(P.EXPLORING)
        m.to(P.TAKEOFF, cell=(1, 2))
        m.to(P.EXPLORING)
        m.to(P.LINK_LOST)
        with pytest.raises(TransitionError, match="link-lost to landing"):
            m.to(P.LANDING)
        m.to(P.RETURNING, reason="link-back")
        m.to(P.LANDING)
        m.to(P.LANDED, at_base=True)
        assert not m.can(P.ABORTED)
    records = [r for r in read_flight_log(path) if r["event"] == "phase"]
    assert [r["phase"] for r in records] == [
        "takeoff",
        "exploring",
        "link-lost",
        "returning",
        "landing",
        "landed",
    ]
    assert records[0]["cell"] == [1, 2] and records[3]["reason"] == "link-back"
