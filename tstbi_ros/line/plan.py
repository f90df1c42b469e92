"""Where a train on a line meets its bridges, and each bridge's model frame.

A bridge's model (:mod:`tstbi_ros.model`) runs the train in the +x direction over
``[0, length]`` with the approach track before and after; the model's piers are equal and its
spans alike, so a train running down the line sees the mirror of the same bridge: its local
coordinate is ``chainage - start`` running up and ``end - chainage`` running down. The
stations keep their line positions, mapped into that frame (so the supports take the nearest
and the up-line stations stay ahead of the train). A train's simulator models the bridge it is
on or approaching, from the moment its tail has left the previous one.
"""

from __future__ import annotations

from dataclasses import dataclass

from tstbi_ros.line.line_file import Line, LineBridge, LineTrain


def local_m(bridge: LineBridge, direction: int, chainage_m: float) -> float:
    """A line chainage in the bridge's model frame for a train running ``direction``."""
    return chainage_m - bridge.start_m if direction > 0 else bridge.end_m - chainage_m


def line_m(bridge: LineBridge, direction: int, local: float) -> float:
    """The inverse of :func:`local_m`."""
    return bridge.start_m + local if direction > 0 else bridge.end_m - local


def bridge_ahead(line: Line, train: LineTrain, head_m: float) -> LineBridge | None:
    """The bridge the train is on or approaching with its leading axle at ``head_m``: the
    first, in its direction, that its tail has not yet left; None past the last."""
    tail = head_m - train.direction * train.length_m
    if train.direction > 0:
        return next((b for b in line.bridges if b.end_m > tail), None)
    return next((b for b in reversed(line.bridges) if b.start_m < tail), None)


@dataclass(frozen=True)
class Meeting:
    """A bridge ahead of a train: its leading axle reaches it ``distance_m`` on, ``eta_s``
    at line speed; ``stations`` (id, local chainage) in the bridge's frame, by position."""

    bridge: LineBridge
    distance_m: float
    eta_s: float
    stations: tuple[tuple[str, float], ...]


def meetings(line: Line, train: LineTrain) -> list[Meeting]:
    """Every bridge the train meets from its start to the end of the line, in order."""
    v = train.speed_kmh / 3.6
    ahead = line.bridges if train.direction > 0 else tuple(reversed(line.bridges))
    out = []
    for b in ahead:
        near = b.start_m if train.direction > 0 else b.end_m
        distance = (near - train.start_m) * train.direction
        if distance < 0.0:
            continue  # behind the train
        frame = sorted(
            ((s.station_id, local_m(b, train.direction, s.chainage_m)) for s in line.stations),
            key=lambda p: p[1],
        )
        out.append(Meeting(b, distance, distance / v, tuple(frame)))
    return out


def namespace(train: LineTrain) -> str:
    """The train's ROS namespace: its topics and services live under it."""
    return f"/trains/{train.train_id}"
