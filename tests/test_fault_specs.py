"""Fault specs: TYPE[@INDEX][:key=value,...], checked against the program."""

from __future__ import annotations

import pytest

from sim.faults import FAULT_TYPES, FaultSpecError, parse_fault

KINDS = ["move", "hand", "move", "hand", "move", "move", "move", "hand", "move", "move"]


def test_spec_with_index_and_keys() -> None:
    fault = parse_fault("arm_offset@3:dx=0.004,dz=-0.001", KINDS)
    assert (fault.type, fault.index) == ("arm_offset", 3)
    assert fault.params == {"dx": 0.004, "dy": 0.0, "dz": -0.001}


def test_default_index() -> None:
    assert parse_fault("missing_part", KINDS).index == 1


BAD_SPECS = [
    ("", "fault '': expected TYPE[@INDEX][:key=value,...]"),
    ("Slip@6", "fault 'Slip@6': expected TYPE[@INDEX][:key=value,...]"),
    (
        "wobble@2",
        "fault 'wobble@2': unknown type 'wobble' (known: " + ", ".join(sorted(FAULT_TYPES)) + ")",
    ),
    ("slip", "fault 'slip': slip needs @INDEX, the instruction during which it happens"),
    ("slip@0", "fault 'slip@0': INDEX must be a whole number from 1, not '0'"),
    ("slip@x", "fault 'slip@x': INDEX must be a whole number from 1, not 'x'"),
    ("slip@11", "fault 'slip@11': the program has 10 instructions, there is no 11"),
    ("slip@4", "fault 'slip@4': slip happens during a MOVE instruction; instruction 4 is not one"),
    (
        "over_close@3",
        "fault 'over_close@3': over_close happens during an OPEN or CLOSE HAND instruction; instruction 3 is not one",
    ),
    (
        "arm_offset@3:dq=1",
        "fault 'arm_offset@3:dq=1': arm_offset takes no 'dq' (its keys: dx, dy, dz)",
    ),
    ("arm_offset@3:dx", "fault 'arm_offset@3:dx': expected key=value, found 'dx'"),
    ("arm_offset@3:dx=far", "fault 'arm_offset@3:dx=far': dx='far' is not a number"),
    ("gripper_jam@2:x=1", "fault 'gripper_jam@2:x=1': gripper_jam takes no 'x' (its keys: none)"),
]


@pytest.mark.parametrize(("spec", "error"), BAD_SPECS, ids=[s or "empty" for s, _ in BAD_SPECS])
def test_bad_spec_gets_its_error(spec: str, error: str) -> None:
    with pytest.raises(FaultSpecError) as caught:
        parse_fault(spec, KINDS)
    assert str(caught.value) == error
