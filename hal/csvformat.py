"""A compiled formatter for the run log's CSV rows: the same bytes as ``"%.9g" % v`` and
``"%d" % v``, ~4× faster than Python's ``%`` on a block of rows.

Why: formatting a 56-value ARAS-Diamond row with Python's ``%`` costs ~8 µs (0.14 µs
a value, CPython's correctly rounded ``dtoa``), the largest single stage of a lockstep
cycle. This kernel formats a whole block (a (rows, columns) float array) in one call.

How it stays byte-identical: a value x ≠ 0 with decimal exponent e (10^e ≤ |x| <
10^(e+1)) has ``%.9g`` digits n = round-half-even(|x| · 10^(8−e)), 10^8 ≤ n < 10^9.
For −14 ≤ e ≤ 8 the factor 10^(8−e) is an exact double (≤ 10^22), and the product is
formed exactly as a double-double (Dekker's two-product; numba compiles without
floating-point contraction, so the split is exact). The rounding direction is then
certain unless the exact fraction lies within 1e-9 of one half; such values, values
outside that exponent range (|x| < 1e-14 or ≥ 1e9), and ``%d`` columns holding a
non-integral or huge value make the kernel flag the row, which is then formatted by
Python's ``%`` (the fallback, and the reference the tests compare the kernel with).
Zeros (signed), NaN and infinities are written as Python writes them.

Compiled with numba when it is available (``cache=True``); :func:`compiled_formatter`
returns None otherwise (or with ``PARADAPT_NO_NUMBA=1``), and the log formats with ``%``.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from control.jit import LazyKernels

#: the format kinds of a column: ``%.9g`` and ``%d``
KIND_G9, KIND_INT = 0, 1
#: bytes a value may take at most (``-1.23456789e-100``; ``%d`` of |v| < 2^53: 17)
MAX_VALUE_BYTES = 18

_POW10 = np.array([float(10 ** i) for i in range(23)])  # exact doubles
_EST10 = np.array([10.0 ** (k - 15) for k in range(38)])  # 1e-15 … 1e22, for estimates


def _k_format(arr: np.ndarray, kinds: np.ndarray, pow10: np.ndarray, est10: np.ndarray,
              out: np.ndarray, row_end: np.ndarray, bad: np.ndarray) -> int:
    """Format ``arr`` (rows, cols) as CSV lines into ``out`` (uint8), ``pow10`` the exact
    10^0 … 10^22, ``est10[k]`` ≈ 10^(k − 15) (for the exponent's estimate); ``row_end[i]`` the
    end offset of row i, ``bad[i]`` = 1 when row i is left to Python (then it takes no
    bytes). Returns the bytes written."""
    nrows, ncols = arr.shape
    digits = np.empty(20, np.int64)
    pos = 0
    for i in range(nrows):
        start = pos
        ok = True
        for c in range(ncols):
            if c > 0:
                out[pos] = 44  # ','
                pos += 1
            x = arr[i, c]
            if kinds[c] == 1:  # %d: int(x), truncation toward zero
                if not (abs(x) < 9007199254740992.0):
                    ok = False
                    break
                v = int(x)
                if v < 0:
                    out[pos] = 45  # '-'
                    pos += 1
                    v = -v
                nd = 0
                while True:
                    digits[nd] = v % 10
                    v //= 10
                    nd += 1
                    if v == 0:
                        break
                for k in range(nd - 1, -1, -1):
                    out[pos] = 48 + digits[k]
                    pos += 1
                continue
            if x != x:  # NaN (Python writes no sign)
                out[pos], out[pos + 1], out[pos + 2] = 110, 97, 110
                pos += 3
                continue
            neg = math.copysign(1.0, x) < 0.0
            ax = -x if neg else x
            if neg:
                out[pos] = 45
                pos += 1
            if ax == 0.0:
                out[pos] = 48
                pos += 1
                continue
            if ax == math.inf:
                out[pos], out[pos + 1], out[pos + 2] = 105, 110, 102
                pos += 3
                continue
            # the decimal exponent from the binary one (log10 costs more than the rest);
            # one below at worst, then one compare with a power of ten (an estimate: the
            # digit loop below checks and corrects it)
            e = int(math.floor((math.frexp(ax)[1] - 1) * 0.3010299956639812))
            if -15 <= e <= 21 and ax >= est10[e + 16]:
                e += 1
            n = 0
            found = False
            for _ in range(3):  # log10 may be one off near a power of ten; carries
                s = 8 - e
                if s < 0 or s > 22:
                    break
                b = pow10[s]
                p = ax * b  # the exact product is p + err (Dekker's two-product)
                ca = 134217729.0 * ax
                ahi = ca - (ca - ax)
                alo = ax - ahi
                cb = 134217729.0 * b
                bhi = cb - (cb - b)
                blo = b - bhi
                err = ((ahi * bhi - p) + ahi * blo + alo * bhi) + alo * blo
                fl = math.floor(p)
                r = (p - fl) + err  # the exact fraction, to ~1e-16
                if abs(r - 0.5) <= 1e-9:
                    break  # at or too near a tie: Python decides
                n = int(fl) + (1 if r > 0.5 else 0)
                if r < -0.5:
                    n -= 1
                if n >= 1000000000:
                    e += 1
                elif n < 100000000:
                    e -= 1
                else:
                    found = True
                    break
            if not found:
                ok = False
                break
            for k in range(8, -1, -1):
                digits[k] = n % 10
                n //= 10
            last = 8  # the last significant digit (trailing zeros are stripped)
            while last > 0 and digits[last] == 0:
                last -= 1
            if -4 <= e < 9:
                if e >= 0:
                    for k in range(e + 1):
                        out[pos] = 48 + digits[k]
                        pos += 1
                    if last > e:
                        out[pos] = 46  # '.'
                        pos += 1
                        for k in range(e + 1, last + 1):
                            out[pos] = 48 + digits[k]
                            pos += 1
                else:
                    out[pos], out[pos + 1] = 48, 46  # '0.'
                    pos += 2
                    for _ in range(-e - 1):
                        out[pos] = 48
                        pos += 1
                    for k in range(last + 1):
                        out[pos] = 48 + digits[k]
                        pos += 1
            else:
                out[pos] = 48 + digits[0]
                pos += 1
                if last > 0:
                    out[pos] = 46
                    pos += 1
                    for k in range(1, last + 1):
                        out[pos] = 48 + digits[k]
                        pos += 1
                out[pos] = 101  # 'e'
                pos += 1
                ex = e
                if ex < 0:
                    out[pos] = 45
                    ex = -ex
                else:
                    out[pos] = 43  # '+'
                pos += 1
                if ex >= 100:
                    out[pos] = 48 + ex // 100
                    pos += 1
                out[pos] = 48 + (ex // 10) % 10
                out[pos + 1] = 48 + ex % 10
                pos += 2
        if ok:
            out[pos] = 10  # '\n'
            pos += 1
            bad[i] = 0
        else:
            pos = start
            bad[i] = 1
        row_end[i] = pos
    return pos


_KERNELS = LazyKernels(lambda jit: jit(_k_format))


def use_compiled(enabled: bool) -> bool:
    """Switch the compiled formatter on or off for the logs opened from now on (benchmarks
    compare both in one process); returns the previous setting."""
    return bool(_KERNELS.use(enabled))


def compiled_formatter() -> Callable[..., int] | None:
    """The compiled :func:`_k_format` (numba, cached on disk), or None without numba, with
    ``PARADAPT_NO_NUMBA=1`` or after ``use_compiled(False)``."""
    kernel: Callable[..., int] | None = _KERNELS.get()
    return kernel


def format_block(kernel: Callable[..., int], arr: np.ndarray, kinds: np.ndarray,
                 rows: list[tuple[float, ...]], fmt: str) -> str:
    """The CSV text of ``rows`` (their float array ``arr``): the kernel's bytes, with the
    rows it flags formatted by ``fmt % row`` (Python, the reference)."""
    nrows, ncols = arr.shape
    out = np.empty(nrows * (ncols * (MAX_VALUE_BYTES + 1) + 1), dtype=np.uint8)
    row_end = np.empty(nrows, dtype=np.int64)
    bad = np.empty(nrows, dtype=np.uint8)
    n = kernel(arr, kinds, _POW10, _EST10, out, row_end, bad)
    text = out[:n].tobytes().decode("ascii")
    if not bad.any():
        return text
    pieces: list[str] = []
    start = 0
    for i, end in enumerate(row_end.tolist()):
        if bad[i]:
            pieces.append(fmt % rows[i])
        else:
            pieces.append(text[start:end])
        start = end
    return "".join(pieces)
