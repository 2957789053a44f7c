"""The MIT codec against an independent encoder written here from the protocol's layout
(not from our C++), and its properties under hypothesis: round trips within half a code, no
command that is a special frame, any byte string decoded or refused."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cartpush import _core

# The AK80-9's MIT-mode ranges (CubeMars AK series driver manual V1.0.8).
RANGE = {"p_min": -12.5, "p_max": 12.5, "v_min": -50.0, "v_max": 50.0, "kp_min": 0.0, "kp_max": 500.0,
         "kd_min": 0.0, "kd_max": 5.0, "t_min": -18.0, "t_max": 18.0}
FIELDS = (("p", 16), ("v", 12), ("kp", 12), ("kd", 12), ("t", 12))
SPECIAL = {bytes([0xFF] * 7 + [b]) for b in (0xFC, 0xFD, 0xFE)}


def code(x, lo, hi, bits):
    """Reference quantiser: clip, scale to 2^bits - 1, nearest code (ours rounds; most
    drivers truncate, a one-code difference)."""
    x = min(hi, max(lo, x))
    return int(math.floor((x - lo) * ((1 << bits) - 1) / (hi - lo) + 0.5))


def value(c, lo, hi, bits):
    return lo + c * (hi - lo) / ((1 << bits) - 1)


def reference_command(p, v, kp, kd, t, r=RANGE):
    """The command frame's bytes, from the layout [p16][v12][kp12][kd12][t12], every field
    capped at 2^n - 2 so that no command reads as a special frame."""
    vals = dict(p=p, v=v, kp=kp, kd=kd, t=t)
    bits = 0
    for name, n in FIELDS:
        c = min(code(vals[name], r[f"{name}_min"], r[f"{name}_max"], n), (1 << n) - 2)
        bits = (bits << n) | c
    return bits.to_bytes(8, "big")


def reference_reply(motor_id, p, v, t, tail=b"", r=RANGE):
    """A reply in the 6-byte layout [id][p16][v12][t12], plus the 7- or 8-byte tail."""
    bits = (code(p, r["p_min"], r["p_max"], 16) << 24) | (code(v, r["v_min"], r["v_max"], 12) << 12)
    bits |= code(t, r["t_min"], r["t_max"], 12)
    return bytes([motor_id]) + bits.to_bytes(5, "big") + tail


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def in_range(name):
    return st.floats(RANGE[f"{name}_min"], RANGE[f"{name}_max"])


@settings(max_examples=400, deadline=None)
@given(p=finite, v=finite, kp=finite, kd=finite, t=finite)
def test_command_bytes_equal_the_reference_encoder(p, v, kp, kd, t):
    data, _ = _core.encode_command(1, p, v, kp, kd, t, RANGE)
    assert data == reference_command(p, v, kp, kd, t)
    assert data not in SPECIAL


@settings(max_examples=400, deadline=None)
@given(p=in_range("p"), v=in_range("v"), t=in_range("t"))
def test_reply_round_trip_within_half_a_code(p, v, t):
    for tail in (b"", b"\xc8", b"\x29\x00"):  # 6-, 7- and 8-byte layouts
        d = _core.decode_reply(reference_reply(7, p, v, t, tail), RANGE)
        assert d["id"] == 7 and d["length"] == 6 + len(tail)
        for key, name, n in (("p", "p", 16), ("v", "v", 12), ("tau", "t", 12)):
            half = (RANGE[f"{name}_max"] - RANGE[f"{name}_min"]) / ((1 << n) - 1) / 2
            assert abs(d[key] - {"p": p, "v": v, "tau": t}[key]) <= half * (1 + 1e-9)


@settings(max_examples=300, deadline=None)
@given(p=in_range("p"), v=in_range("v"), kp=in_range("kp"), kd=in_range("kd"), t=in_range("t"))
def test_command_round_trip_within_half_a_code_below_the_cap(p, v, kp, kd, t):
    data, saturated = _core.encode_command(2, p, v, kp, kd, t, RANGE)
    assert saturated == 0
    bits = int.from_bytes(data, "big")
    shift = 64
    for (name, n), x in zip(FIELDS, (p, v, kp, kd, t)):
        shift -= n
        c = (bits >> shift) & ((1 << n) - 1)
        lo, hi = RANGE[f"{name}_min"], RANGE[f"{name}_max"]
        q = (hi - lo) / ((1 << n) - 1)
        # within half a code, or one code at the very top where the cap at 2^n - 2 applies
        assert abs(value(c, lo, hi, n) - x) <= (q if c == (1 << n) - 2 else q / 2) * (1 + 1e-9)


def test_the_top_of_every_range_is_not_exit_motor_mode():
    # p, v, kp, kd at their maxima and tau near its own once gave FF FF FF FF FF FF FF FD.
    for k in range(8):
        t = RANGE["t_max"] - k * 36.0 / 4095
        data, _ = _core.encode_command(1, 12.5, 50.0, 500.0, 5.0, t, RANGE)
        assert data not in SPECIAL and data[:7] != b"\xff" * 7
    assert _core.encode_command(1, 1e9, 1e9, 1e9, 1e9, 1e9, RANGE)[0] == bytes.fromhex("fffeffeffeffeffe")


@settings(max_examples=500, deadline=None)
@given(data=st.binary(max_size=12))
def test_any_bytes_decode_or_are_refused(data):
    if 6 <= len(data) <= 8:
        d = _core.decode_reply(data, RANGE)
        assert d["id"] == data[0] and all(math.isfinite(d[k]) for k in ("p", "v", "tau"))
        if len(data) == 7:
            assert d["voltage_code"] == data[6]
        if len(data) == 8:
            assert (d["temperature_c"], d["error"]) == (data[6], data[7])
    else:
        with pytest.raises(ValueError) as err:
            _core.decode_reply(data, RANGE)
        assert str(err.value) == f"a reply frame has 6, 7 or 8 bytes, got {len(data)}"


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"t_max": float("nan")}, "range: t_max must be finite, got nan"),
        ({"p_min": 20.0}, "range: p_min must be below p_max"),
        ({"kd_max": -1.0}, "range: kd_min must be below kd_max"),
        ({"kd_min": -1.0}, "range: motor gain ranges must not be negative"),
        ({"v_max": True}, "range: v_max must be a number, got True"),
        ({"kp_max": "500"}, "range: kp_max must be a number, got '500'"),
        ({"tau_max": 1.0}, "range: unknown key 'tau_max'"),
    ],
)
def test_bad_ranges_are_refused(edit, message):
    for call in (lambda r: _core.encode_command(1, 0, 0, 0, 0, 0, r), lambda r: _core.decode_reply(bytes(6), r)):
        with pytest.raises(ValueError) as err:
            call({**RANGE, **edit})
        assert str(err.value) == message
    missing = dict(RANGE)
    del missing["t_min"]
    with pytest.raises(ValueError) as err:
        _core.decode_reply(bytes(6), missing)
    assert str(err.value) == "range: 't_min' is missing"


def test_bad_command_values_are_refused():
    with pytest.raises(ValueError) as err:
        _core.encode_command(1, float("nan"), 0, 0, 0, 0, RANGE)
    assert str(err.value) == "p must be finite, got nan"
    with pytest.raises(ValueError) as err:
        _core.encode_command(1, 0, 0, "1", 0, 0, RANGE)
    assert str(err.value) == "kp must be a number, got '1'"
    with pytest.raises(ValueError) as err:
        _core.encode_command(2048, 0, 0, 0, 0, 0, RANGE)
    assert str(err.value) == "can_id must be in 0..2047, got 2048"
    with pytest.raises(ValueError) as err:
        _core.encode_command(10**30, 0, 0, 0, 0, 0, RANGE)
    assert str(err.value) == f"can_id must be in 0..2047, got {10**30}"
    with pytest.raises(ValueError) as err:
        _core.decode_reply("abcdef", RANGE)
    assert str(err.value) == "data must be bytes, got 'abcdef'"
