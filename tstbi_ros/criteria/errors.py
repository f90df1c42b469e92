"""Errors of the safety core."""

from tstbi_ros.datafiles import DataFileError


class SafetyConfigError(DataFileError):
    """A limit set or an advisory policy is unknown, incomplete or out of range."""
