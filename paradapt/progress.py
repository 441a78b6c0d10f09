"""Progress bars of the long commands (``bench``, ``compare``, ``calibrate``): tqdm on
stderr, switched off by itself when stderr is not a terminal (CI, pipes, systemd's
journal), so logs get no bar characters."""

from __future__ import annotations

import sys
from typing import IO, Any


def bar(total: float, desc: str = "", unit: str = "it", file: IO[str] | None = None,
        quiet: bool = False, **kw: Any) -> Any:
    """A tqdm bar of ``total`` on ``file`` (default stderr), disabled unless ``file`` is a
    terminal (and not ``quiet``). Use as a context manager; ``update(n)``,
    ``set_description(text)``; ``.disable`` tells whether it shows."""
    from tqdm import tqdm

    stream = file if file is not None else sys.stderr
    tty = bool(getattr(stream, "isatty", lambda: False)())
    return tqdm(total=total, desc=desc, unit=unit, file=stream, disable=quiet or not tty,
                dynamic_ncols=True, leave=True, **kw)


class RunBar:
    """The ``progress`` callable of :class:`hal.loop.ControlLoop` for a sequence of runs:
    one bar over all their simulated seconds (``compare``), advanced as each run goes."""

    def __init__(self, bar_: Any, label: str = "") -> None:
        self.bar = bar_
        self.label = label
        self._t = 0.0

    def __call__(self, k: int, t: float, err: tuple, u: list) -> None:
        if t > self._t:
            self.bar.update(t - self._t)
            self._t = t
        if self.label:
            self.bar.set_description(self.label.strip(), refresh=False)

    def done(self) -> None:
        """Count the rest of the run (its last cycles after the last report)."""
        self.bar.refresh()
