"""StreamingMetrics: tracking_metrics over chunks, in bounded memory."""

from __future__ import annotations

import numpy as np
import pytest

from control.metrics import StreamingMetrics, tracking_metrics


@pytest.mark.parametrize("chunks", [[20001], [1] * 7 + [19994], [250] * 80 + [1], [3333] * 6 + [3]])
def test_chunked_rows_give_the_metrics_of_the_whole(chunks: list[int]) -> None:
    rng = np.random.default_rng(3)
    t = np.arange(20001) * 1e-3
    err = np.column_stack([1e-3 * np.sin(3 * t) + 1e-5 * rng.standard_normal(len(t)),
                           np.where(t < 12, 2e-3, -4e-4) * np.cos(t)])
    whole = tracking_metrics(t, err)
    sm = StreamingMetrics(2)
    i = 0
    for n in chunks:
        sm.add(t[i:i + n], err[i:i + n])
        i += n
    assert i == len(t)
    got = sm.metrics()
    for key, ref in whole.items():
        np.testing.assert_allclose(got[key], ref, rtol=1e-12, atol=0, err_msg=key)
    # only the chunks that reach into the 5 s window are kept
    assert sum(len(c[0]) for c in sm._tail) <= 5000 + max(chunks)


def test_no_rows_and_one_row() -> None:
    sm = StreamingMetrics(2)
    assert all(np.isnan(v).all() for v in sm.metrics().values())
    sm.add(np.array([0.0]), np.array([[1e-3, -2e-3]]))
    ref = tracking_metrics(np.array([0.0]), np.array([[1e-3, -2e-3]]))
    assert sm.metrics() == ref


def test_a_nan_error_propagates_as_in_the_whole() -> None:
    t = np.arange(100) * 1e-3
    err = np.zeros((100, 1))
    err[40, 0] = np.nan
    sm = StreamingMetrics(1)
    sm.add(t[:50], err[:50])
    sm.add(t[50:], err[50:])
    got, ref = sm.metrics(), tracking_metrics(t, err)
    for key in ref:
        assert np.isnan(got[key][0]) == np.isnan(ref[key][0]), key
