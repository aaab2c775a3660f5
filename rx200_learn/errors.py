"""Typed exceptions. Each message says what was wrong and what to do about it."""


class RX200Error(Exception):
    """Base class of every error raised on purpose by rx200_learn."""


class ConfigError(RX200Error, ValueError):
    """A configuration file or value is malformed or inconsistent (message names the file and key)."""


class UnreachableError(RX200Error, ValueError):
    """Inverse kinematics found no solution inside the joint limits (message gives the reason)."""


class CalibrationError(RX200Error, ValueError):
    """Camera calibration failed: too few views or tags, or a solution that does not fit (message says which)."""
