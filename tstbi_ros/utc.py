"""One way to write a UTC time: ISO 8601 with ``Z``, milliseconds where the time has a
fraction of a second (``2024-01-01T00:00:00Z``, ``1940-05-19T04:36:41.025Z``)."""

from __future__ import annotations

from datetime import UTC, datetime


def iso_utc(t: datetime) -> str:
    """``t`` (aware, or naive and meant as UTC, as ObsPy's ``UTCDateTime.datetime``)."""
    t = t.replace(tzinfo=UTC) if t.tzinfo is None else t.astimezone(UTC)
    spec = "milliseconds" if t.microsecond else "seconds"
    return t.replace(tzinfo=None).isoformat(timespec=spec) + "Z"


def iso_utc_ns(ns: int) -> str:
    """A time in nanoseconds since the Unix epoch."""
    return iso_utc(datetime.fromtimestamp(ns * 1e-9, tz=UTC))
