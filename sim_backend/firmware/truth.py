"""The plant's true state shared out of the firmware process (simulation only).

When the plant lives in ``python -m sim_backend.firmware.process``, the parent still needs
its true state for a simulated camera and for logging. The process publishes it in a
named shared-memory block that the parent reads without blocking and without touching
the wire protocol. A seqlock (even counter = stable) makes each read consistent.

Layout (little-endian): uint64 seq, float64 t_s, uint64 n, then n float64 values.
"""

from __future__ import annotations

import _posixshmem  # type: ignore[import-not-found]
import struct
from multiprocessing import resource_tracker, shared_memory

import numpy as np

_HEAD = struct.Struct("<QdQ")
_CREATED_HERE: set[str] = set()  # blocks this process created (tracked once already)


def _buffer(shm: shared_memory.SharedMemory) -> memoryview:
    """The block's memory; a clear error instead of a None once the block is closed."""
    buf = shm.buf
    if buf is None:
        raise ValueError(f"shared-memory block {shm.name!r} is closed")
    return buf


def _untrack(shm: shared_memory.SharedMemory) -> None:
    """Take ``shm`` out of this process's resource tracker (Python < 3.13 tracks every
    block it creates or attaches, and unlinks or warns about it at exit)."""
    try:
        # _name is the tracker's key (with the leading "/"); private, so not in the stubs.
        resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]
    except (AttributeError, KeyError):
        pass


class TruthWriter:
    """Creates the block and publishes (t_s, values) into it."""

    def __init__(self, name: str, n_values: int) -> None:
        if n_values < 1:
            raise ValueError(f"n_values {n_values!r} must be >= 1")
        self.n = n_values
        self.shm = shared_memory.SharedMemory(name=name, create=True, size=_HEAD.size + 8 * n_values)
        _CREATED_HERE.add(name)
        # not the resource tracker's: when this process is killed (the kill-firmware
        # fault) the parent, which named the block, removes it; the tracker would only
        # print a "leaked shared_memory" warning about it
        _untrack(self.shm)
        self._seq = 0
        buf = _buffer(self.shm)
        _HEAD.pack_into(buf, 0, 0, 0.0, n_values)
        self._values = np.ndarray((n_values,), dtype="<f8", buffer=buf, offset=_HEAD.size)
        self._values[:] = np.nan

    def publish(self, t_s: float, values: np.ndarray) -> None:
        """Write one sample (``values`` flattened must have ``n_values`` entries)."""
        v = np.ravel(values)
        if v.shape != (self.n,):
            raise ValueError(f"{v.shape[0]} values, expected {self.n}")
        buf = _buffer(self.shm)
        self._seq += 1  # odd: writing
        struct.pack_into("<Q", buf, 0, self._seq)
        struct.pack_into("<d", buf, 8, t_s)
        self._values[:] = v
        self._seq += 1  # even: stable
        struct.pack_into("<Q", buf, 0, self._seq)

    def close(self) -> None:
        """Release and remove the block."""
        del self._values
        self.shm.close()
        try:  # shm_unlink without the tracker's unregister (see __init__)
            _posixshmem.shm_unlink(self.shm._name)  # type: ignore[attr-defined]
        except FileNotFoundError:
            pass
        _CREATED_HERE.discard(self.shm.name.lstrip("/"))


class TruthReader:
    """Attaches to a block by name and reads the latest consistent sample."""

    def __init__(self, name: str) -> None:
        self.shm = shared_memory.SharedMemory(name=name, create=False)
        # Python < 3.13 registers attached blocks with the resource tracker, which would
        # unlink the writer's block when this process exits: the writer owns it.
        if name not in _CREATED_HERE:
            _untrack(self.shm)
        _, _, n = _HEAD.unpack_from(_buffer(self.shm), 0)
        self.n = int(n)

    def read(self, retries: int = 100) -> tuple[int, float, np.ndarray] | None:
        """(seq, t_s, values) of the latest sample, or None if none stable was seen."""
        buf = _buffer(self.shm)
        for _ in range(retries):
            seq1, t_s, _ = _HEAD.unpack_from(buf, 0)
            if seq1 % 2:
                continue
            values = np.frombuffer(buf, dtype="<f8", count=self.n, offset=_HEAD.size).copy()
            (seq2,) = struct.unpack_from("<Q", buf, 0)
            if seq1 == seq2:
                return seq1 // 2, t_s, values
        return None

    def close(self) -> None:
        """Detach (the writer owns and removes the block)."""
        self.shm.close()
