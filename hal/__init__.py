"""paradapt.hal: device roles with a lifecycle, backends chosen by name, the loop,
the safety supervisor and the run log.

Roles (``hal.base``): :class:`~hal.base.Drives`, :class:`~hal.base.Encoders`,
:class:`~hal.base.Tracker`, bundled in a :class:`~hal.base.Rig`. Backends build a Rig
by name (``hal.registry.open_rig``).
"""
