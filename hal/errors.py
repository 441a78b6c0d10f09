"""Exception tree of the HAL, split by phase."""

from __future__ import annotations


class HalError(Exception):
    """Base of every HAL error."""


class ConfigureError(HalError):
    """Opening communication or validating configuration failed (nothing was enabled)."""


class OperateError(HalError):
    """A cyclic call failed while the device was configured or active."""


class HalTimeout(OperateError):
    """A device did not answer within its deadline."""


class DriveFault(OperateError):
    """A drive reported fault bits.

    Attributes:
        drive: index of the drive (0-based).
        bits: the raw fault bits the drive reported.
    """

    def __init__(self, drive: int, bits: int, message: str = "") -> None:
        super().__init__(message or f"drive {drive} fault bits 0x{bits:04x}")
        self.drive = drive
        self.bits = bits


class LifecycleError(HalError):
    """A call was made in a lifecycle state that does not allow it."""
