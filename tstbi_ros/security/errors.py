"""Errors of message authentication."""

from __future__ import annotations


class SecurityError(Exception):
    """Base of the package's errors."""


class KeyFileError(SecurityError):
    """A key folder or key file that cannot be used: the message names the file and why."""
