"""The publishing thread shared by the nodes that stream (player, ground_motion, probes).

The thread runs the node's ``_stream()`` body; ``finished`` is set when it ends and ``error``
holds what it raised. A publish that races a SIGINT/SIGTERM shutdown is a stop, not a failure.
The runner (``nodes.spin_nodes``) watches both.
"""

from __future__ import annotations

import threading
import time


def wait_for_subscribers(
    publishers: list, timeout_s: float, stop: threading.Event, count: int = 1
) -> bool:
    """Wait until every publisher has ``count`` subscriptions, or the timeout; True if so.
    Matching is two-sided: once the writer sees its readers, the readers get 0.3 s to see it."""
    deadline = time.monotonic() + timeout_s
    while count and time.monotonic() < deadline and not stop.is_set():
        if all(p.get_subscription_count() >= count for p in publishers):
            time.sleep(0.3)
            return True
        time.sleep(0.02)
    return count == 0


class StreamWorker:
    """Mixin for a ``rclpy.node.Node`` that streams from a thread of its own."""

    def start_stream(self, name: str) -> None:
        self.error: BaseException | None = None
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._stream_main, name=name, daemon=True)
        self._thread.start()

    def _stream(self) -> None:  # the node's body
        raise NotImplementedError

    def _stream_main(self) -> None:
        try:
            self._stream()
        except BaseException as exc:
            if self.context.ok():  # after shutdown a failed publish is the stop itself
                self.error = exc
        finally:
            self.finished.set()

    def wait_acked(self, publishers: list, timeout_s: float) -> list:
        """Wait until every subscriber has acknowledged what ``publishers`` sent, or
        ``timeout_s``, in 50 ms slices, so that a stop request (SIGINT/SIGTERM) is honoured
        at once. Returns the publishers not (yet) acknowledged."""
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        pending = [p for p in publishers if p.get_subscription_count()]
        while pending and not self._stop.is_set() and time.monotonic() < deadline:
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.05))]
        return pending

    def stop_stream(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
