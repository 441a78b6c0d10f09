"""The compiled CSV formatter (hal.csvformat) writes exactly the bytes of Python's ``%``
(the fallback, and the reference), and a log written through it is the same file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hal.csvformat import compiled_formatter, format_block
from hal.runlog import RunLog

KERNEL = compiled_formatter()
needs_kernel = pytest.mark.skipif(
    KERNEL is None, reason="numba is not installed (or PARADAPT_NO_NUMBA is set): % formats")


def _both(rows: list[tuple[float, ...]], n_int: int = 0) -> tuple[str, str]:
    ncol = len(rows[0])
    fmt = ",".join(["%.9g"] * (ncol - n_int) + ["%d"] * n_int) + "\n"
    kinds = np.array([0] * (ncol - n_int) + [1] * n_int, dtype=np.uint8)
    arr = np.array(rows, dtype=float)
    return format_block(KERNEL, arr, kinds, rows, fmt), "".join(fmt % r for r in rows)


@needs_kernel
def test_edge_values_are_written_as_python_writes_them() -> None:
    edge = [0.0, -0.0, math.nan, -math.nan, math.inf, -math.inf, 1.0, -1.0, 0.1, 1e-4,
            9.99999999e-5, 1e-5, 123456789.0, 999999999.4, 999999999.5, 999999999.6,
            9.9999999949, 9.9999999951, 1e9, 1e10, 1.5e300, 5e-324, 2.2250738585072014e-308,
            1e-14, 9.999999999e-15, 1e-15, 0.5, 1234567895.0, 0.1234567895, 12345.6789,
            2.0 ** 52, 2.0 ** 53 + 2, 3.141592653589793, -2.718281828459045]
    rows = [tuple(edge[i:i + 5]) for i in range(0, len(edge) - 4)]
    got, want = _both(rows)
    assert got == want


@needs_kernel
def test_integer_columns_are_written_as_python_writes_them() -> None:
    rows = [(0.5, 0, 1), (1.5, True, False), (2.5, -7, 12345678901), (3.5, 2.9, -2.9)]
    got, want = _both(rows, n_int=2)
    assert got == want


@needs_kernel
def test_a_row_python_refuses_is_refused_the_same_way() -> None:
    with pytest.raises(ValueError):  # %d of NaN: Python's own error, from the fallback
        _both([(0.5, math.nan)], n_int=1)


@needs_kernel
@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=6,
                max_size=6), st.integers(-30, 12))
def test_random_values_at_every_scale(values: list[float], scale: int) -> None:
    rows = [tuple(values), tuple(v * 10.0 ** scale for v in values)]
    got, want = _both(rows)
    assert got == want


@needs_kernel
def test_random_blocks_as_a_log_holds_them() -> None:
    rng = np.random.default_rng(7)
    vals = rng.standard_normal((2000, 20)) * 10.0 ** rng.uniform(-16, 11, size=(2000, 20))
    vals[rng.random(vals.shape) < 0.05] = 0.0
    m = rng.random(vals.shape) < 0.1  # short decimals (trailing zeros to strip)
    vals[m] = np.round(vals[m] * 1e3) / 1e3
    rows = [tuple(r) for r in vals.tolist()]
    got, want = _both(rows)
    assert got == want


@pytest.mark.parametrize("threaded", [False, True])
def test_the_log_file_is_the_same_with_and_without_the_kernel(tmp_path: Path,
                                                              threaded: bool) -> None:
    if KERNEL is None:
        pytest.skip("numba is not installed (or PARADAPT_NO_NUMBA is set)")
    cols = ["t_s", "x_m", "e_m", "saturated", "feasible"]
    blocks: dict[bool, list[np.ndarray]] = {True: [], False: []}
    for compiled in (True, False):
        rng = np.random.default_rng(3)  # the same rows for both
        with RunLog(tmp_path / f"{compiled}.csv", cols, flush_rows=50, threaded=threaded,
                    int_columns=["saturated", "feasible"], compiled=compiled,
                    on_block=blocks[compiled].append) as log:
            for k in range(333):
                log.write((k * 1e-3, float(rng.standard_normal()), 1e-6 * k, k % 3 == 0, 1))
    a = (tmp_path / "True.csv").read_bytes()
    assert a == (tmp_path / "False.csv").read_bytes()
    assert a.count(b"\n") == 334
    np.testing.assert_array_equal(np.concatenate(blocks[True]), np.concatenate(blocks[False]))
