"""``paradapt doctor`` (being split by check family: see :mod:`paradapt.doctor.links`)."""

from paradapt.doctor.links import *  # noqa: F401,F403
