"""paradapt application layer: the ``paradapt`` command, scenarios, runs, plots and reports.

The libraries below it (``control``, ``firmware_bridge``, ``hal``, ``vision``,
``sim_backend``) do not import this package.
"""

__version__ = "0.1.0"
