"""Fixtures of the CLI tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.cli._bounded import Worker


@pytest.fixture(scope="session")
def worker() -> Iterator[Worker]:
    """One bounded worker process for the session (see tests/cli/_bounded_worker.py)."""
    w = Worker()
    yield w
    w.close()
