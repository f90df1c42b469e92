"""Bad input and failing callbacks, handled the same way by every node.

- :class:`InputFaults`: a message that fails its checks is dropped (or used as the receiver's
  rules say), counted per topic and station (or train), and logged at WARN with both - the
  first of each kind at once, then every 100th, so a flood of bad messages cannot flood the
  log.
- :func:`guarded`: a callback that raises unexpectedly first drives the node's fail-safe
  output (``node.fail_safe(text)``: the safety node a latched STOP, the simulator a DIVERGED
  response, the train braking), then marks the node failed, so that its runner exits 1
  naming the topic.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable


class CallbackError(RuntimeError):
    """An unexpected exception in a subscription or timer callback."""


class InputFaults:
    def __init__(self, logger) -> None:
        self.logger = logger
        self.counts: Counter[tuple[str, str]] = Counter()

    def report(self, topic: str, source: str, problem: str) -> None:
        key = (topic, source)
        self.counts[key] += 1
        n = self.counts[key]
        if n == 1 or n % 100 == 0:
            self.logger.warning(f"bad message #{n} on {topic} from {source}: {problem}")

    def summary(self) -> str:
        return ", ".join(f"{t} {s}: {n}" for (t, s), n in sorted(self.counts.items()))


def guarded(node, topic: str, callback: Callable) -> Callable:
    """``callback`` wrapped for a subscription on ``topic`` of ``node`` (see module doc)."""

    def run(*args):
        try:
            callback(*args)
        except Exception as exc:
            if getattr(node, "error", None) is not None:
                return
            text = f"unexpected {type(exc).__name__} in the {topic} callback: {exc}"
            try:
                node.fail_safe(text)
            except Exception as inner:
                text += f" (and the fail-safe output failed: {inner})"
            node.error = CallbackError(text)

    return run
