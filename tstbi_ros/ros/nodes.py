"""The node registry (``tstbi node NAME``) and the runner shared by the CLI and the launcher.

Exit codes of a node process: 0 done or stopped by SIGINT/SIGTERM; 1 failed while running;
2 bad parameters, arguments or input found at start-up.
"""

from __future__ import annotations

import importlib
import importlib.resources
import os
import signal
import sys
import threading
from typing import Any

from tstbi_ros.ros.env import ensure_localhost_discovery

# name -> (module, class); imported lazily so `tstbi --help` does not load rclpy.
NODE_KINDS: dict[str, tuple[str, str]] = {
    "ground_motion": ("tstbi_ros.ros.ground_motion", "GroundMotionNode"),
    "recorder": ("tstbi_ros.ros.recorder", "RecorderNode"),
    "simulator": ("tstbi_ros.ros.simulator", "SimulatorNode"),
    "player": ("tstbi_ros.ros.player", "PlayerNode"),
    "safety": ("tstbi_ros.ros.safety", "SafetyNode"),
    "train": ("tstbi_ros.ros.train", "TrainNode"),
    "line_monitor": ("tstbi_ros.ros.line_monitor", "LineMonitorNode"),
    "probe_source": ("tstbi_ros.ros.probe", "ProbeSourceNode"),
    "probe_sink": ("tstbi_ros.ros.probe", "ProbeSinkNode"),
}

# Environment a node needs before its modules load numpy: the simulator's BLAS runs on one
# thread, so its sums are done in one order and a replay is bit-identical at any speed
# (a threaded gemv splits its sums by the machine's state) and it uses the one core it has.
_ONE_THREAD = {
    "OPENBLAS_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
}
NODE_ENVIRONMENT: dict[str, dict[str, str]] = {"simulator": _ONE_THREAD, "safety": _ONE_THREAD}

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2


def node_class(kind: str) -> Any:
    """The node class of ``kind`` (imported only now: each pulls in its own stack)."""
    if kind not in NODE_KINDS:
        raise KeyError(f"unknown node {kind!r}; known nodes: {', '.join(sorted(NODE_KINDS))}")
    module, cls = NODE_KINDS[kind]
    return getattr(importlib.import_module(module), cls)


def _log_error(text: str) -> None:
    print(f"[ERROR] {text}", file=sys.stderr, flush=True)


_STOP = threading.Event()


def stop_requested() -> bool:
    """Whether SIGINT/SIGTERM has asked this process to end."""
    return _STOP.is_set()


def install_stop_handlers() -> None:
    """SIGINT/SIGTERM ask the spin loop to end; the nodes are then destroyed while their
    context is still valid, and only then is it shut down. (rclpy's own handlers shut the
    context down from the signal, under callbacks still running: a node could crash in its
    teardown, seen as a rare SIGSEGV at exit.)"""
    _STOP.clear()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: _STOP.set())
    import faulthandler

    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: the stacks


def spin_nodes(nodes: list, executor, required: list | None = None) -> int:
    """Spin until SIGINT/SIGTERM, a node error, any ``required`` node finishing, or every node
    finishing (nodes that can finish have a ``finished`` event; the others run until stopped).

    Returns the exit code: 1 if any node reported an error, else 0.
    """
    import rclpy

    for node in nodes:
        executor.add_node(node)
    required = required or []
    try:
        while rclpy.ok() and not _STOP.is_set():
            executor.spin_once(timeout_sec=0.05)
            if any(getattr(n, "error", None) for n in nodes):
                break
            if any(n.finished.is_set() for n in required if hasattr(n, "finished")):
                break
            if all(hasattr(n, "finished") and n.finished.is_set() for n in nodes):
                break
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except Exception as exc:
        # a callback raised: this node failed; its fail-safe output first, then exit 1
        if not rclpy.ok():  # ... unless the context was being shut down (SIGINT/SIGTERM):
            return EXIT_OK  # rclpy can raise from a half-destroyed entity then; a stop
        text = f"{type(exc).__name__}: {exc}"
        for node in nodes:
            if hasattr(node, "fail_safe"):
                try:
                    node.fail_safe(text)
                except Exception as inner:
                    text += f" (fail-safe output failed: {inner})"
        _log_error(text)
        return EXIT_FAILED
    code = EXIT_OK
    for node in nodes:
        error = getattr(node, "error", None)
        if error is not None:
            _log_error(f"node {node.get_name()}: {type(error).__name__}: {error}")
            code = EXIT_FAILED
    return code


def raise_priority(kind: str, priority: int) -> str:
    """A real-time round-robin priority for this process and the threads it starts from
    here on (the DDS threads too; not its child processes): the simulator and the safety
    node are clocked by the ground motion and must not wait behind best-effort work (a
    look-ahead, a recorder, a shell). Not on a single core (a flat-out replay would starve
    the rest) nor with ``TSTBI_REALTIME=0``; falls back to a lower nice value, then to
    nothing. Returns what it got."""
    if os.environ.get("TSTBI_REALTIME", "1") == "0":
        return "normal priority (TSTBI_REALTIME=0)"
    if (os.cpu_count() or 1) >= 2:
        try:
            policy = os.SCHED_RR | getattr(os, "SCHED_RESET_ON_FORK", 0)
            os.sched_setscheduler(0, policy, os.sched_param(priority))
            return f"real-time priority SCHED_RR {priority}"
        except (AttributeError, OSError):
            pass
    try:
        os.nice(-5)
        return "nice -5 (no real-time priority here)"
    except OSError:
        return "normal priority (neither real-time nor a lower nice value allowed)"


def _runs_lockstep(argv: list[str]) -> bool:
    """Whether ``--ros-args`` set ``lockstep:=true`` (read before rclpy parses them: the
    priority is set before the DDS threads start)."""
    return any(a.replace(" ", "").lower() == "lockstep:=true" for a in argv)


def deliver_pending(node, timeout_s: float = 2.0) -> list[str]:
    """Wait (at most ``timeout_s`` in all) until every reliable subscriber has acknowledged
    what ``node`` published: a node that exits right after its last publish (the simulator at
    the end of the stream) would otherwise take the samples still being sent with it, and a
    recorder would miss the end of the run. Returns the topics not (yet) acknowledged."""
    import time

    from rclpy.duration import Duration

    deadline = time.monotonic() + timeout_s
    pending = []
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if not pub.wait_for_all_acked(Duration(seconds=max(left, 0.0))):
            pending.append(pub.topic_name)
    return pending


def _spin_profiled(node, executor, kind: str) -> int:
    """Spin the node; with ``$TSTBI_PROFILE_DIR`` set, under cProfile on the process's CPU
    time (the executor's thread: every callback; time waiting is not counted), its statistics
    written there as ``<kind>-<pid>.prof`` at the end."""
    folder = os.environ.get("TSTBI_PROFILE_DIR")
    if not folder:
        return spin_nodes([node], executor)
    import cProfile
    import time
    from pathlib import Path

    profile = cProfile.Profile(time.process_time)
    profile.enable()
    try:
        return spin_nodes([node], executor)
    finally:
        profile.disable()
        Path(folder).mkdir(parents=True, exist_ok=True)
        profile.dump_stats(str(Path(folder) / f"{kind}-{os.getpid()}.prof"))


TEARDOWN_LIMIT_S = 10.0


def _teardown_watchdog(kind: str, outcome: list[int]):
    """A timer that ends the process with the run's exit code if tearing the node down takes
    over ``TEARDOWN_LIMIT_S``: Fast DDS's participant deletion can spin for ever waiting for
    a discovery callback (``DomainParticipantImpl::set_listener``, eProsima/Fast-DDS issue
    6513; seen here once in a player that had played its bag), and a finished run must not
    hang its caller. Everything the node writes is closed before the participant goes."""

    def cut() -> None:
        print(
            f"[WARN] [{kind}]: the DDS teardown has not ended after {TEARDOWN_LIMIT_S:g} s "
            f"(Fast DDS participant deletion): exiting with the run's code {outcome[0]}",
            file=sys.stderr,
            flush=True,
        )
        os._exit(outcome[0])

    timer = threading.Timer(TEARDOWN_LIMIT_S, cut)
    timer.daemon = True
    timer.start()
    return timer


def run_node(kind: str, argv: list[str]) -> int:
    """Run one node of ``kind`` with ROS arguments ``argv`` (``--ros-args -p k:=v ...``)."""
    ensure_localhost_discovery()
    for key, value in NODE_ENVIRONMENT.get(kind, {}).items():
        os.environ[key] = value
    try:
        cls = node_class(kind)
    except KeyError as exc:
        _log_error(str(exc.args[0]))
        return EXIT_USAGE
    priority = getattr(cls, "REALTIME_PRIORITY", None)
    if priority and _runs_lockstep(argv):  # clocked by the model: nothing to keep up with,
        got = "normal priority (lockstep replay)"  # and a flat-out run would starve the rest
    else:
        got = raise_priority(kind, priority) if priority else ""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from tstbi_ros.ros.params import ParameterError
    from tstbi_ros.ros.pylog import route_python_logging
    from tstbi_ros.ros.shm import remove_half_created_ports

    for name in remove_half_created_ports():  # one would hang this node's start for ever
        print(
            f"[WARN] [{kind}]: removed /dev/shm/{name} (a port its creator never initialised)",
            file=sys.stderr,
            flush=True,
        )
    rclpy.init(args=[f"tstbi-{kind}", *argv], signal_handler_options=SignalHandlerOptions.NO)
    install_stop_handlers()
    node = None
    executor = SingleThreadedExecutor()
    outcome = [EXIT_FAILED]  # the run's exit code, once it has one
    try:
        try:
            node = cls()
            route_python_logging(node.get_logger())
            if got:
                node.get_logger().info(got)
        except ParameterError as exc:
            _log_error(str(exc))
            outcome[0] = EXIT_USAGE
            return EXIT_USAGE
        except Exception as exc:
            # bad input found at start-up: a bag, a file, a type
            _log_error(f"node {kind}: {exc}")
            outcome[0] = EXIT_USAGE
            return EXIT_USAGE
        outcome[0] = _spin_profiled(node, executor, kind)
        return outcome[0]
    finally:
        watchdog = _teardown_watchdog(kind, outcome)
        executor.shutdown(timeout_sec=1.0)  # no callback may run while the node is destroyed
        if node is not None:
            # a stop request must end within a second; a finished run waits longer for acks
            wait_s = 0.5 if _STOP.is_set() else 2.0
            pending = deliver_pending(node, wait_s) if rclpy.ok() else []
            if pending:
                print(
                    f"[WARN] [{kind}]: exiting with messages on {', '.join(pending)} not yet "
                    "acknowledged",
                    file=sys.stderr,
                )
            node.destroy_node()
        rclpy.try_shutdown()
        watchdog.cancel()
