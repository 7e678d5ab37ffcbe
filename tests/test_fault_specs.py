"""Fault specs: TYPE[@INDEX][:key=value,...], checked against the program."""

from __future__ import annotations

import pytest

from reprise.bridge.errors import FaultSpecError
from reprise.sim.faults import FAULT_TYPES, parse_fault

KINDS = ["move", "hand", "move", "hand", "move", "move", "move", "hand", "move", "move"]
SLOTS = [0.05, 0.05, 0.05]  # three 5 cm parts in the feeder
COMPOUND = ["move", "compound", "hand"]


def test_spec_with_index_and_keys() -> None:
    fault = parse_fault("arm_offset@3:dx=0.004,dz=-0.001", KINDS, SLOTS)
    assert (fault.type, fault.index) == ("arm_offset", 3)
    assert fault.params == {"dx": 0.004, "dy": 0.0, "dz": -0.001}


def test_numbers_as_python_writes_them() -> None:
    fault = parse_fault("slip@6:force=.5,friction=1e-1", KINDS, SLOTS)
    assert (fault.params["force"], fault.params["friction"]) == (0.5, 0.1)
    assert parse_fault("slip@6:force=2.", KINDS, SLOTS).params["force"] == 2.0


def test_default_index() -> None:
    assert parse_fault("missing_part", KINDS, SLOTS).index == 1


def test_a_part_of_a_compound_instruction() -> None:
    fault = parse_fault("slip@2.3", COMPOUND, SLOTS)
    assert (fault.index, fault.part) == (2, 3)
    assert fault.aims_at((2, 3)) and not fault.aims_at((2, 2)) and not fault.aims_at((3, None))
    assert parse_fault("missing_part@2", COMPOUND, SLOTS).aims_at((2, 1))


BAD_SPECS = [
    ("", "fault '': expected TYPE[@INDEX][:key=value,...]"),
    ("Slip@6", "fault 'Slip@6': expected TYPE[@INDEX][:key=value,...]"),
    (
        "wobble@2",
        "fault 'wobble@2': unknown type 'wobble' (known: " + ", ".join(sorted(FAULT_TYPES)) + ")",
    ),
    ("slip", "fault 'slip': slip needs @INDEX, the instruction during which it happens"),
    ("slip@0", "fault 'slip@0': INDEX must be K or K.P, whole numbers from 1, not '0'"),
    ("slip@x", "fault 'slip@x': INDEX must be K or K.P, whole numbers from 1, not 'x'"),
    ("slip@6.0", "fault 'slip@6.0': INDEX must be K or K.P, whole numbers from 1, not '6.0'"),
    (
        "slip@6.2",
        "fault 'slip@6.2': instruction 6 is not defined by other instructions: it has no part 2",
    ),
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
    ("arm_offset@3:dx=nan", "fault 'arm_offset@3:dx=nan': dx='nan' is not a finite number"),
    ("arm_offset@3:dx=inf", "fault 'arm_offset@3:dx=inf': dx='inf' is not a finite number"),
    ("arm_offset@3:dx=1e400", "fault 'arm_offset@3:dx=1e400': dx='1e400' is not a finite number"),
    ("arm_offset@3:dx=5", "fault 'arm_offset@3:dx=5': dx=5 is out of range: from -0.2 to 0.2 m"),
    (
        "missing_part:slot=7",
        "fault 'missing_part:slot=7': slot=7 is out of range: from 1 to 3 (a feeder slot of the program)",
    ),
    (
        "missing_part:slot=0",
        "fault 'missing_part:slot=0': slot=0 is out of range: from 1 to 3 (a feeder slot of the program)",
    ),
    (
        "missing_part:slot=-1",
        "fault 'missing_part:slot=-1': slot=-1 is out of range: from 1 to 3 (a feeder slot of the program)",
    ),
    ("missing_part:slot=1.5", "fault 'missing_part:slot=1.5': slot='1.5' must be a whole number"),
    ("slip@6:at=5", "fault 'slip@6:at=5': at=5 is out of range: from 0 to 1 of the move"),
    ("slip@6:force=-1", "fault 'slip@6:force=-1': force=-1 is out of range: from 0 to 20 N"),
    (
        "size_variation:ds=-0.06",
        "fault 'size_variation:ds=-0.06': ds=-0.06 makes the 0.05 m part in slot 1 -0.01 m; parts are from 0.01 to 0.08 m (the hand's opening)",
    ),
    (
        "size_variation:ds=0.04",
        "fault 'size_variation:ds=0.04': ds=0.04 makes the 0.05 m part in slot 1 0.09 m; parts are from 0.01 to 0.08 m (the hand's opening)",
    ),
    (
        "obstacle@3:size=-1",
        "fault 'obstacle@3:size=-1': size=-1 is out of range: from 0.01 to 0.2 m",
    ),
    (
        "over_close@2:dw=-0.05",
        "fault 'over_close@2:dw=-0.05': dw=-0.05 is out of range: from 0 to 0.08 m",
    ),
    # written as the grammar says, and nothing else
    ("slip@6:force=1,force=2", "fault 'slip@6:force=1,force=2': force is given twice"),
    ("slip@6:", "fault 'slip@6:': expected key=value, found ''"),
    ("slip@6:force=1,", "fault 'slip@6:force=1,': expected key=value, found ''"),
    (" slip@6", "fault ' slip@6': expected TYPE[@INDEX][:key=value,...]"),
    ("slip@6 ", "fault 'slip@6 ': INDEX must be K or K.P, whole numbers from 1, not '6 '"),
    (
        "slip@\uff16",
        "fault 'slip@\uff16': INDEX must be K or K.P, whole numbers from 1, not '\uff16'",
    ),
    ("slip@6:force=1_0", "fault 'slip@6:force=1_0': force='1_0' is not a number"),
    ("slip@6:force= 1", "fault 'slip@6:force= 1': force=' 1' is not a number"),
    ("slip@6:force=\u0661", "fault 'slip@6:force=\u0661': force='\u0661' is not a number"),
    (
        "touch_sensor_stuck:value=2",
        "fault 'touch_sensor_stuck:value=2': value=2 is out of range: from 0 to 1 (0: nothing, 1: contact)",
    ),
]


@pytest.mark.parametrize(("spec", "error"), BAD_SPECS, ids=[s or "empty" for s, _ in BAD_SPECS])
def test_bad_spec_gets_its_error(spec: str, error: str) -> None:
    with pytest.raises(FaultSpecError) as caught:
        parse_fault(spec, KINDS, SLOTS)
    assert str(caught.value) == error


@pytest.mark.parametrize(
    ("spec", "error"),
    [
        (
            "slip@2",
            "fault 'slip@2': instruction 2 is defined by other instructions: name the part during which slip happens, @2.P",
        ),
        ("missing_part", "fault 'missing_part': the program has no feeder, so no slot"),
    ],
)
def test_compound_instructions_and_no_feeder(spec: str, error: str) -> None:
    with pytest.raises(FaultSpecError) as caught:
        parse_fault(spec, COMPOUND, [])
    assert str(caught.value) == error


@pytest.mark.parametrize("name", sorted(FAULT_TYPES))
@pytest.mark.parametrize(
    ("kinds", "parts", "slots"),
    [
        (KINDS, [[]] * len(KINDS), SLOTS),
        (COMPOUND, [[], ["hand", "move", "hand", "move"], []], SLOTS),
        (COMPOUND, [[], ["move", "hand"], []], []),  # no feeder: no slot to take a part from
    ],
)
def test_where_a_fault_can_strike_is_what_a_spec_may_name(
    name: str, kinds: list[str], parts: list[list[str]], slots: list[float]
) -> None:
    """The positions the API offers and a campaign draws from (FaultType.positions) are
    exactly the instructions and parts parse_fault accepts."""
    ftype = FAULT_TYPES[name]
    offered = set(ftype.positions(kinds, parts, len(slots)))
    every = {str(i) for i in range(1, len(kinds) + 1)} | {
        f"{i}.{p}" for i, ps in enumerate(parts, start=1) for p in range(1, len(ps) + 1)
    }
    for at in sorted(every):
        try:
            parse_fault(f"{name}@{at}", kinds, slots, parts)
            accepted = True
        except FaultSpecError:
            accepted = False
        assert accepted == (at in offered), at
