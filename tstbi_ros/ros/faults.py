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

import inspect
from collections import Counter
from collections.abc import Callable


def _binds(callback: Callable, n: int) -> bool:
    try:
        inspect.signature(callback).bind(*range(n))
        return True
    except TypeError:
        return False


def takes_info(callback: Callable) -> bool:
    """True when ``callback`` takes (message, MessageInfo): rclpy passes the info (whose
    ``publication_sequence_number`` counts per writer) only to a callback of exactly two
    parameters, so every wrapper keeps its callback's arity."""
    return not _binds(callback, 1) and _binds(callback, 2)


def same_arity(callback: Callable, run: Callable[..., None]) -> Callable:
    """``run(*args)`` as a callable of ``callback``'s arity: none (a timer), the message, or
    the message and its MessageInfo."""
    if takes_info(callback):

        def with_info(msg, info) -> None:
            run(msg, info)

        return with_info
    if _binds(callback, 1):

        def message_only(msg) -> None:
            run(msg)

        return message_only

    def no_args() -> None:
        run()

    return no_args


class CallbackError(RuntimeError):
    """An unexpected exception in a subscription or timer callback."""


class RateLimitedLog:
    """At most one line per key and ``period_s``: the first at once, the next one saying how
    many came meanwhile (a storm of alerts, 1000 per second, logs one line a second)."""

    def __init__(self, logger, period_s: float = 1.0) -> None:
        self.logger, self.period_s = logger, period_s
        self._state: dict[str, tuple[float, int]] = {}  # key -> (last logged, since then)

    def info(self, key: str, text: str) -> None:
        import time

        now = time.monotonic()
        last, held = self._state.get(key, (-float("inf"), 0))
        if now - last < self.period_s:
            self._state[key] = (last, held + 1)
            return
        more = f" (and {held} more in the last {now - last:.1f} s)" if held else ""
        self.logger.info(text + more)
        self._state[key] = (now, 0)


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

    return same_arity(callback, run)
