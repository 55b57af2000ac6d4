"""The wire format: round trips, every rejection reason, and a fuzz of the pure decoder."""

from __future__ import annotations

import struct
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uavfleet.core.fusion import FusionMap
from uavfleet.core.grid import Cell
from uavfleet.fusion import codec
from uavfleet.fusion.codec import (
    Claim,
    Command,
    CommandMsg,
    DecodeError,
    Delta,
    Kind,
    MissionError,
    VehicleState,
    decode,
    delta_cells,
    encode,
    obstacle_cells,
)

KEY = bytes(range(32))
M = "survey-7"


def sample_map(seed: int = 0, shape=(5, 7), agents=3) -> FusionMap:
    rng = np.random.default_rng(seed)
    fmap = FusionMap.empty(shape, agents)
    for _ in range(20):
        fmap.visit(
            int(rng.integers(agents)), (int(rng.integers(shape[0])), int(rng.integers(shape[1])))
        )
    return fmap


BODIES = [
    VehicleState(3, Cell(4, 5), Cell(4, 6), 2, "GUIDED", 76.5, 1),
    VehicleState(3, Cell(0, 0), None, 0, "", None, 0),
    Delta((5, 7), 3, delta_cells([(1, 2, 1), (4, 6, 3)])),
    Delta((5, 7), 3, delta_cells([(1, 2, 1)]), obstacle_cells([(0, 1), (4, 6)])),
    Delta((5, 7), 3, delta_cells([]), obstacle_cells([(2, 2)])),
    Claim(Cell(2, 3), 17),
    Claim(None),
    CommandMsg(Command.RETURN),
    CommandMsg(Command.RETURN, 2),
    {"node": "v3", "counters": {"received": 4}},
]


@pytest.mark.parametrize("key", [None, KEY])
@pytest.mark.parametrize("body", BODIES, ids=lambda b: type(b).__name__)
def test_round_trip(body, key):
    data = encode(M, 3, 12345678901, body, key)
    msg = decode(data, M, key)
    assert (msg.sender, msg.seq, msg.mission) == (3, 12345678901, M)
    if isinstance(body, Delta):
        assert msg.body.shape == body.shape and msg.body.num_agents == body.num_agents
        assert np.array_equal(msg.body.cells, body.cells)
        assert np.array_equal(msg.body.obstacles, body.obstacles)
    else:
        assert msg.body == body


def test_snapshot_round_trip():
    fmap = sample_map()
    msg = decode(encode(M, codec.SENDER_INFRA, 1, fmap, KEY), M, KEY)
    assert msg.kind is Kind.SNAPSHOT and msg.body.same_as(fmap)


def test_delta_is_small_per_cell():
    one = encode(M, 1, 1, Delta((64, 64), 4, delta_cells([(1, 2, 1)])), KEY)
    ten = encode(M, 1, 1, Delta((64, 64), 4, delta_cells([(i, 2, 1) for i in range(10)])), KEY)
    assert len(one) < 64
    assert (len(ten) - len(one)) / 9 == 6  # 2 + 2 + 2 bytes per further cell


def reason(data: bytes, key: bytes | None = KEY, mission: str = M) -> str:
    with pytest.raises(DecodeError) as info:
        decode(data, mission, key)
    return info.value.reason


def test_rejections_name_their_reason():
    good = encode(M, 1, 5, Claim(Cell(1, 1)), KEY)
    assert reason(good, mission="other") == "mission"
    assert reason(encode("other", 1, 5, Claim(Cell(1, 1)), KEY)) == "mission"
    assert reason(encode(M, 1, 5, Claim(Cell(1, 1)))) == "auth"  # unsigned
    assert reason(encode(M, 1, 5, Claim(Cell(1, 1)), b"x" * 32)) == "auth"  # wrong key
    flipped = bytearray(good)
    flipped[-20] ^= 1  # body byte: the tag no longer matches
    assert reason(bytes(flipped)) == "auth"
    assert reason(good[:2] + bytes([9]) + good[3:]) == "version"
    assert reason(b"XX" + good[2:]) == "garbage"
    assert reason(good[:10]) == "truncated"
    assert reason(b"\0" * (codec.MAX_MESSAGE_BYTES + 1)) == "oversize"
    unsigned = encode(M, 1, 5, Claim(Cell(1, 1)))
    assert reason(unsigned[:-1], key=None) == "truncated"
    assert reason(unsigned + b"\0", key=None) == "truncated"


def test_delta_cells_must_lie_in_the_grid():
    bad = encode(M, 1, 1, Delta((5, 7), 3, delta_cells([(5, 0, 1)])))
    assert reason(bad, key=None) == "garbage"
    zero = encode(M, 1, 1, Delta((5, 7), 3, delta_cells([(1, 0, 0)])))
    assert reason(zero, key=None) == "garbage"


def test_mission_names_are_checked():
    with pytest.raises(MissionError):
        codec.check_mission("a/b")
    with pytest.raises(MissionError):
        codec.check_mission("x" * 33)


def test_unsigned_decoder_accepts_signed_messages():
    msg = decode(encode(M, 1, 5, Claim(Cell(1, 1)), KEY), M, None)
    assert msg.body == Claim(Cell(1, 1))


def _check_only_decode_errors(data: bytes, key: bytes | None) -> None:
    try:
        decode(data, M, key)
    except DecodeError:
        pass


def test_fuzz_random_and_mutated_payloads():
    """12 000 payloads: random bytes, and valid messages with flipped, cut, inserted bytes.
    Only DecodeError may come out; with a key, no mutated message may be accepted."""
    rng = np.random.default_rng(2026)
    seeds = [encode(M, 2, 9, body, key) for body in [*BODIES, sample_map()] for key in (None, KEY)]
    accepted_signed_mutants = 0
    for i in range(12_000):
        if i % 4 == 0:
            data = rng.bytes(int(rng.integers(0, 120)))
            if i % 8 == 0:  # plausible header, random rest
                data = codec.MAGIC + bytes([codec.SCHEMA_VERSION, int(rng.integers(0, 8))]) + data
        else:
            base = bytearray(seeds[int(rng.integers(len(seeds)))])
            op = int(rng.integers(3))
            pos = int(rng.integers(len(base)))
            if op == 0:
                base[pos] ^= 1 << int(rng.integers(8))
            elif op == 1:
                del base[pos:]
            else:
                base[pos:pos] = rng.bytes(int(rng.integers(1, 5)))
            data = bytes(base)
        for key in (None, KEY):
            _check_only_decode_errors(data, key)
        if i % 4 and data not in seeds:
            try:
                decode(data, M, KEY)
                accepted_signed_mutants += 1
            except DecodeError:
                pass
    assert accepted_signed_mutants == 0


@settings(max_examples=300, deadline=None, database=None)
@given(st.binary(max_size=200))
def test_hypothesis_garbage_never_escapes(data):
    _check_only_decode_errors(data, None)
    _check_only_decode_errors(data, KEY)
    _check_only_decode_errors(codec.MAGIC + bytes([1]) + data, None)


@settings(max_examples=200, deadline=None, database=None)
@given(
    row=st.integers(0, 0xFFFE),
    col=st.integers(0, 0xFFFE),
    layer=st.integers(0, 255),
    mode=st.text(max_size=10),
    battery=st.one_of(st.none(), st.floats(0, 100, width=32)),
    seq=st.integers(0, 2**64 - 1),
)
@example(row=0, col=0, layer=0, mode="\x80\x80\x80\u0800" + "\U00010000" * 7, battery=None, seq=0)
def test_hypothesis_state_round_trip(row, col, layer, mode, battery, seq):
    state = VehicleState(7, Cell(row, col), None, layer, mode, battery, 2)
    msg = decode(encode(M, 7, seq, state, KEY), M, KEY)
    # A mode longer than 32 UTF-8 bytes is cut to its longest prefix of whole characters that fits.
    kept = mode
    while len(kept.encode("utf-8")) > 32:
        kept = kept[:-1]
    assert msg.body == replace(state, mode=kept) and msg.seq == seq


def test_state_header_layout_is_stable():
    """The documented byte layout (docs/zenoh.md): magic, version, kind, flags, sender, seq."""
    data = encode("m", 0x0102, 0x0A0B0C0D, Claim(Cell(1, 2), 3))
    assert data[:2] == b"UF"
    assert struct.unpack_from("<BBBHQB", data, 2) == (1, Kind.CLAIM, 0, 0x0102, 0x0A0B0C0D, 1)
    assert data[16:17] == b"m" and len(data) == 17 + 8


def test_a_delta_without_obstacles_is_the_same_bytes_as_before_they_existed():
    delta = Delta((5, 7), 3, delta_cells([(1, 2, 1)]))
    # the envelope of a claim (8 body bytes) plus a 7-byte delta head and one 6-byte cell
    assert len(encode(M, 1, 1, delta)) == len(encode(M, 1, 1, Claim(None))) - 8 + 7 + 6


@pytest.mark.parametrize(
    "body, cut, reason",
    [
        (Delta((5, 7), 3, delta_cells([(1, 2, 1)]), obstacle_cells([(5, 0)])), 0, "garbage"),
        (Delta((5, 7), 3, delta_cells([]), obstacle_cells([(1, 1), (2, 2)])), 3, "truncated"),
        (Delta((5, 7), 3, delta_cells([])), 0, "garbage"),
    ],
)  # fmt: skip
def test_bad_sensed_obstacles_are_rejected(body, cut, reason):
    data = encode(M, 1, 1, body)
    with pytest.raises(DecodeError) as err:
        decode(data[: len(data) - cut], M)
    assert err.value.reason == reason
