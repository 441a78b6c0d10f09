"""The application's configuration error, shared by the modules that read scenarios,
robot files and gains files (kept here, importing nothing, so that none of them has to
import another to raise it)."""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario key or value is not allowed; the message says which and why."""
