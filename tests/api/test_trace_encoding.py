"""The stored trace format of ``calib_store.runs`` (encode/decode)."""

from __future__ import annotations

import numpy as np
import pytest

from backend.sim import get_scenario, simulate
from calib_store.runs import decode_trace, encode_trace, trace_columns


@pytest.fixture(scope="module")
def hill_trace():
    return simulate(get_scenario("hill-10deg"), seed=7).trace


def test_round_trip_is_exact_in_the_storage_precision(hill_trace):
    blob = encode_trace(hill_trace)
    back = decode_trace(blob)
    assert list(back) == list(hill_trace) == trace_columns(blob)
    assert back["t_s"].dtype == np.float64
    np.testing.assert_array_equal(back["t_s"], hill_trace["t_s"])
    assert back["gear"].dtype.kind == "i"
    np.testing.assert_array_equal(back["gear"], hill_trace["gear"])
    for name, values in hill_trace.items():
        np.testing.assert_array_equal(back[name], values.astype(back[name].dtype), err_msg=name)
        np.testing.assert_allclose(back[name], values, rtol=1e-6, atol=1e-30, err_msg=name)


def test_compact(hill_trace):
    blob = encode_trace(hill_trace)
    raw = sum(np.asarray(v, dtype=np.float64).nbytes for v in hill_trace.values())
    assert len(blob) < raw / 8, (len(blob), raw)


def test_column_selection_and_unknown_columns(hill_trace):
    blob = encode_trace(hill_trace)
    part = decode_trace(blob, ["speed_kmh", "t_s"])
    assert list(part) == ["speed_kmh", "t_s"]
    with pytest.raises(KeyError, match="warp"):
        decode_trace(blob, ["warp"])


def test_identical_columns_are_stored_once():
    rng = np.random.default_rng(0)
    noise = rng.normal(size=5000).astype(np.float32)
    one = encode_trace({"t_s": np.arange(5000) * 0.01, "a": noise})
    two = encode_trace({"t_s": np.arange(5000) * 0.01, "a": noise, "b": noise.copy()})
    assert len(two) - len(one) < 200  # a header entry, not another 20 kB payload
    np.testing.assert_array_equal(decode_trace(two)["b"], noise)


def test_delta_filter_on_smooth_signals_is_lossless():
    t = np.arange(10_000) * 0.01
    ramp = (t * 3.3).astype(np.float32)
    blob = encode_trace({"t_s": t, "ramp": ramp, "neg": -ramp})
    back = decode_trace(blob)
    np.testing.assert_array_equal(back["ramp"], ramp)
    np.testing.assert_array_equal(back["neg"], -ramp)
    np.testing.assert_array_equal(back["t_s"], t)


def test_special_values_and_empty_traces():
    x = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-40], dtype=np.float64)
    back = decode_trace(encode_trace({"t_s": np.arange(6.0), "x": x}))["x"]
    assert np.isnan(back[2]) and np.isposinf(back[3]) and np.isneginf(back[4])
    assert np.signbit(back[1]) and back[0] == 0.0
    empty = decode_trace(encode_trace({"t_s": np.zeros(0), "x": np.zeros(0)}))
    assert empty["x"].size == 0


def test_bad_input_is_rejected():
    with pytest.raises(ValueError, match="differ"):
        encode_trace({"t_s": np.zeros(3), "x": np.zeros(4)})
    with pytest.raises(ValueError, match="one-dimensional"):
        encode_trace({"x": np.zeros((2, 2))})
    with pytest.raises(ValueError, match="magic"):
        decode_trace(b"nope" + bytes(10))
