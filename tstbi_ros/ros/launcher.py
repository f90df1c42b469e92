"""Start a launch configuration's nodes as OS processes (or in one executor) and supervise them.

Multi-process: each node runs as ``python -m tstbi_ros node KIND --ros-args ...`` in its own
process group; its output is forwarded line by line with a ``[name]`` prefix. SIGINT or SIGTERM
to the launcher stops every node (SIGINT, then SIGTERM, then SIGKILL after the stop timeout).
A node that fails (non-zero exit, killed) ends the launch and the launcher exits 1 naming it,
after the fail-safe path has run: the safety node and the recorders stay up until the safety
node has published its advisory for the loss (its ``ADVISORY`` line that names the lost
input - a silent simulator, ground-motion or train node -, at most ``FAILSAFE_WAIT_S``; not
awaited where a latched STOP is in force already or the safety node does not read the lost
node) and the recorders have had ``RECORD_GRACE_S`` to store it; then the rest is stopped.
When the safety node itself dies, the train nodes and the recorders stay up until each train
node has taken the loss of its advisory writer as STOP (its liveliness, a
1 s lease: at most ``TRAIN_STOP_WAIT_S``) and the recorders have held ``BRAKING_RECORD_S``
of its braking TrainStates. A dead recorder's bag is reindexed. ``failure`` says which node,
how and when (and why, where its output said: "no space left on device"). A node that
finishes cleanly ends the launch only if it is ``required``; when every node has finished
cleanly the launcher exits 0. Children get SIGTERM if the launcher itself dies.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass

from tstbi_ros.ros.env import DISCOVERY_VAR, PROFILES_VAR, dds_profile
from tstbi_ros.ros.launch_config import LaunchConfig, NodeSpec
from tstbi_ros.ros.params import parameter_arguments

EXIT_OK = 0
EXIT_NODE_FAILED = 1
# the safety node's silence rules fire after 0.5 s (+ its 50 ms watchdog); on a loaded
# machine later: the wait ends as soon as its advisory for the loss is out
FAILSAFE_WAIT_S = 5.0
RECORD_GRACE_S = 1.0  # for the recorders to receive and store that advisory
# what the safety node's advisory for the loss of a node it reads says (safety/triggers.py)
LOSS_WORDS = {
    "simulator": "no TrainResponse for",
    "ground_motion": "no GroundMotion for",
    "train": "no TrainState for",
}
TRAIN_STOP_WAIT_S = 3.0  # the advisory writer's lease (1 s) and the train's own check
BRAKING_RECORD_S = 1.5  # the brake delay (0.5 s) and a second of braking, recorded
TRAIN_STOP_LINE = "advisory publisher is lost"  # the train node's words for it
NO_SPACE = "No space left on device"


def ros_arguments(spec: NodeSpec) -> list[str]:
    """``--ros-args`` for one node: its name, namespace and parameters (values as JSON)."""
    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    if spec.namespace:
        args += [
            "-r",
            f"__ns:={spec.namespace if spec.namespace.startswith('/') else '/' + spec.namespace}",
        ]
    return args + parameter_arguments(spec.parameters)


def child_environment(config: LaunchConfig) -> dict[str, str]:
    env = dict(os.environ)
    env[DISCOVERY_VAR] = config.discovery_range
    ours = {dds_profile("loopback_fastdds.xml"), dds_profile("quick_acks_fastdds.xml")}
    if env.get(PROFILES_VAR, "") in ours | {""}:  # a profile the user named is kept
        loopback = config.discovery_range == "LOCALHOST"
        env[PROFILES_VAR] = dds_profile(
            "loopback_fastdds.xml" if loopback else "quick_acks_fastdds.xml"
        )
    if config.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(config.domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _libc():
    try:
        import ctypes

        return ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:  # not glibc Linux: no parent-death signal
        return None


_LIBC = _libc()  # loaded here: the child between fork and exec only calls into it


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the launcher dies (Linux prctl), so a killed
    launcher leaves no orphan nodes behind."""
    if _LIBC is not None:
        pr_set_pdeathsig = 1
        _LIBC.prctl(pr_set_pdeathsig, signal.SIGTERM)


@dataclass
class _Child:
    spec: NodeSpec
    process: subprocess.Popen
    forwarder: threading.Thread


def _describe(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


class Launcher:
    """Runs a :class:`LaunchConfig` until a signal or until a node exits."""

    def __init__(self, config: LaunchConfig, *, out=None) -> None:
        self.config = config
        self.out = out or sys.stdout
        self._lock = threading.Lock()
        self._stop_requested = threading.Event()
        self.children: list[_Child] = []
        self.failure: dict | None = None  # the node whose failure ended the launch
        self.stop_times: dict[str, float] = {}  # node -> seconds from its stop signal to exit
        self._t0 = time.monotonic()
        # per namespace: monotonic time of its safety node's latest ADVISORY line, and the line
        self._advisory: dict[str, tuple[float, str]] = {}
        self._train_stop_at: dict[str, float] = {}  # and when its train took that node's loss
        self._no_space: set[str] = set()  # nodes whose output said ENOSPC

    def _print(self, text: str) -> None:
        with self._lock:
            self.out.write(text + "\n")
            self.out.flush()

    def _forward(self, name: str, stream, kind: str = "", ns: str = "") -> None:
        for line in iter(stream.readline, ""):
            if kind == "safety" and "ADVISORY #" in line:
                self._advisory[ns] = (time.monotonic(), line)
            if kind == "train" and TRAIN_STOP_LINE in line:
                self._train_stop_at[ns] = time.monotonic()
            if NO_SPACE in line:
                self._no_space.add(name)
            self._print(f"[{name}] {line.rstrip()}")
        stream.close()

    def _start(self, spec: NodeSpec, env: dict[str, str]) -> _Child:
        cmd = [sys.executable, "-m", "tstbi_ros", "node", spec.kind, *ros_arguments(spec)]
        process = subprocess.Popen(
            cmd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        forwarder = threading.Thread(
            target=self._forward,
            args=(spec.label, process.stdout, spec.kind, spec.ns),
            daemon=True,
        )
        forwarder.start()
        self._print(f"[launch] started {spec.label} ({spec.kind}), pid {process.pid}")
        return _Child(spec, process, forwarder)

    def request_stop(self, *_: object) -> None:
        self._stop_requested.set()

    def _stop_all(self) -> None:
        """Stop every node still running: the publishers first, the recorders last, so that
        what the others send as they exit (their last samples, being acknowledged) is still
        recorded."""
        last = [c for c in self.children if c.spec.kind == "recorder"]
        self._stop([c for c in self.children if c not in last])
        self._stop(last)
        for child in self.children:
            child.forwarder.join(timeout=2.0)
        if self.stop_times:
            self._print(
                "[launch] exit after the stop signal: "
                + ", ".join(f"{n} {t:.2f} s" for n, t in self.stop_times.items())
            )

    def _stop(self, children: list[_Child]) -> None:
        running = [c for c in children if c.process.poll() is None]
        for sig, wait_s in (
            (signal.SIGINT, self.config.stop_timeout_s),
            (signal.SIGTERM, 2.0),
            (signal.SIGKILL, 2.0),
        ):
            for child in running:
                if child.process.poll() is None:
                    if sig is not signal.SIGINT:
                        self._print(f"[launch] {child.spec.label} did not stop: {sig.name}")
                    with contextlib.suppress(ProcessLookupError):
                        child.process.send_signal(sig)
            deadline = time.monotonic() + wait_s
            t_sig = time.monotonic()
            while time.monotonic() < deadline and any(c.process.poll() is None for c in running):
                time.sleep(0.02)
                for c in running:
                    if c.process.poll() is not None and c.spec.label not in self.stop_times:
                        self.stop_times[c.spec.label] = time.monotonic() - t_sig
            running = [c for c in running if c.process.poll() is None]
            if not running:
                break

    def _train_stop_wait(self, dead: _Child) -> None:
        """The safety node is dead: keep the trains and recorders up until the train nodes
        have taken it as STOP, and their braking is recorded."""
        died = time.monotonic()
        trains = [c for c in self._peers(dead) if c.spec.kind == "train"]
        if not trains or any(c.process.poll() is not None for c in trains):
            return
        deadline = died + TRAIN_STOP_WAIT_S

        def stop_at() -> float:
            ns = dead.spec.ns
            at = self._train_stop_at.values() if not ns else [self._train_stop_at.get(ns, -1.0)]
            return max(at, default=-1.0)

        while time.monotonic() < deadline and stop_at() < died:
            time.sleep(0.01)
        if stop_at() >= died:
            self._print(
                f"[launch] the train took the loss of {dead.spec.label} as STOP "
                f"{stop_at() - died:.2f} s after it; recording its braking for "
                f"{BRAKING_RECORD_S:g} s"
            )
        else:
            self._print(
                f"[launch] no STOP from the train within {TRAIN_STOP_WAIT_S:g} s of the loss "
                f"of {dead.spec.label}; recording {BRAKING_RECORD_S:g} s more"
            )
        time.sleep(BRAKING_RECORD_S)

    def _peers(self, dead: _Child) -> list[_Child]:
        """The nodes a failure of ``dead`` concerns: its namespace's (a train's node set), or
        every node for one in the root namespace."""
        ns = dead.spec.ns
        return [c for c in self.children if c is not dead and (not ns or c.spec.ns == ns)]

    def _latest_advisory(self, dead: _Child) -> tuple[float, str]:
        """(when, line) of the newest ADVISORY of the safety node that decides on ``dead``'s
        loss: its namespace's, or any for a node in the root namespace."""
        ns = dead.spec.ns
        if ns:
            return self._advisory.get(ns, (-1.0, ""))
        return max(self._advisory.values(), default=(-1.0, ""))

    def _fail_safe_wait(self, dead: _Child) -> None:
        """Keep the safety node and the recorders up until the safety node has said what the
        loss of ``dead`` means (its next advisory), and the recorders have stored it; for
        the safety node's own loss, the trains' STOP (:meth:`_train_stop_wait`)."""
        if dead.spec.kind == "safety":
            self._train_stop_wait(dead)
            return
        died = time.monotonic()
        safety = [c for c in self._peers(dead) if c.spec.kind == "safety"]
        if not safety or any(c.process.poll() is not None for c in safety):
            return
        words = LOSS_WORDS.get(dead.spec.kind)
        if words is None:  # the safety node does not read it: nothing of its to wait for
            time.sleep(RECORD_GRACE_S)
            return
        deadline = died + FAILSAFE_WAIT_S
        found = stands = False
        while time.monotonic() < deadline:
            at, line = self._latest_advisory(dead)
            # an advisory decided before the loss may still come out after it: the one for
            # the loss names it; a latched STOP already in force cannot rise further
            found = at >= died and words in line
            stands = "STOP" in line and "(latched)" in line and words not in line
            if found or stands:
                break
            time.sleep(0.01)
        if found:
            self._print(
                f"[launch] the safety node published its advisory "
                f"{self._latest_advisory(dead)[0] - died:.2f} s after the loss of "
                f"{dead.spec.label}"
            )
        else:
            self._print(
                f"[launch] no new advisory for the loss of {dead.spec.label} "
                + ("(a latched STOP is in force)" if stands else f"within {FAILSAFE_WAIT_S:g} s")
                + "; the advisory in force stands"
            )
        time.sleep(RECORD_GRACE_S)

    def _failure_of(self, child: _Child) -> dict:
        """The record of ``child``'s failure, now (the launch's ``failure``)."""
        return {
            "node": child.spec.label,
            "kind": child.spec.kind,
            "how": _describe(child.process.returncode),
            "at_s": round(time.monotonic() - self._t0, 3),
        }

    def _contains(self, child: _Child) -> bool:
        """Whether ``child``'s failure stays within its namespace (the launch says so, and it
        has one: a train's node set; the shared nodes of the root namespace end the launch)."""
        return self.config.contain_failures == "namespace" and bool(child.spec.ns)

    def _contain(self, child: _Child) -> None:
        """A node failed in a namespace: say so, remember the first failure (the exit code),
        wait for its namespace's fail-safe advisory, and let everything else run on."""
        when = time.monotonic() - self._t0
        if self.failure is None:
            self.failure = self._failure_of(child)
        self._print(
            f"[launch] node {child.spec.label} {_describe(child.process.returncode)} at "
            f"{when:.2f} s after the start; the rest of {child.spec.ns} and the other "
            "namespaces go on"
        )
        if child.spec.kind != "recorder":
            self._fail_safe_wait(child)

    def _reindex_dead_recorders(self) -> None:
        for c in self.children:
            if c.spec.kind != "recorder" or c.process.returncode in (0, None):
                continue
            output = c.spec.parameters.get("output", "")
            try:
                from tstbi_ros.bag.reindex import reindex

                reader = reindex(output)
                self._print(
                    f"[launch] recorder {c.spec.label} died: bag {output} reindexed "
                    f"({reader.message_count} messages)"
                )
            except Exception as exc:
                self._print(
                    f"[launch] recorder {c.spec.label} died and its bag could not be "
                    f"reindexed here ({exc}); run: tstbi bag reindex {output}"
                )

    def run(self) -> int:
        previous = {
            s: signal.signal(s, self.request_stop) for s in (signal.SIGINT, signal.SIGTERM)
        }
        self._t0 = time.monotonic()
        try:
            env = child_environment(self.config)
            for spec in self.config.nodes:
                self.children.append(self._start(spec, env))
            ended: _Child | None = None  # the node whose exit ends the launch
            contained: list[_Child] = []  # failures kept within their namespace
            while not self._stop_requested.is_set() and ended is None:
                exited = [c for c in self.children if c.process.poll() is not None]
                for child in exited:
                    if child in contained:
                        continue
                    if child.process.returncode != 0 and self._contains(child):
                        contained.append(child)
                        self._contain(child)
                    elif child.process.returncode != 0 or child.spec.required:
                        ended = child
                        break
                if ended is None and len(exited) == len(self.children):
                    self._print("[launch] every node finished")
                    return EXIT_NODE_FAILED if contained else EXIT_OK
                self._stop_requested.wait(0.05)
            if ended is not None and ended.process.returncode != 0:
                when = time.monotonic() - self._t0
                self.failure = self._failure_of(ended)
                if ended.spec.label in self._no_space:
                    self.failure["why"] = "no space left on device"
                self._print(
                    f"[launch] node {ended.spec.label} {_describe(ended.process.returncode)} "
                    f"at {when:.2f} s after the start"
                )
                if ended.spec.kind != "recorder":
                    self._fail_safe_wait(ended)
            self._stop_all()
            self._reindex_dead_recorders()
            if ended is None:
                failed = [
                    c
                    for c in self.children
                    if c.process.returncode not in (0, -signal.SIGINT, -signal.SIGTERM)
                ]
                for c in failed:
                    self._print(f"[launch] node {c.spec.label} {_describe(c.process.returncode)}")
                if failed and self.failure is None:
                    self.failure = self._failure_of(failed[0])
                self._print("[launch] stopped on request")
                return EXIT_NODE_FAILED if failed else EXIT_OK
            code = ended.process.returncode
            if code == 0:
                self._print(
                    f"[launch] required node {ended.spec.label} finished; stopped the rest"
                )
                return EXIT_NODE_FAILED if contained else EXIT_OK
            self._print(
                f"[launch] node {ended.spec.label} {_describe(code)}; stopped the rest "
                f"{time.monotonic() - self._t0 - self.failure['at_s']:.2f} s after its death"
            )
            return EXIT_NODE_FAILED
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def run_single_process(config: LaunchConfig) -> int:
    """All nodes in one process and one executor (parameters as overrides)."""
    os.environ.update(
        {
            k: v
            for k, v in child_environment(config).items()
            if k in (DISCOVERY_VAR, "ROS_DOMAIN_ID")
        }
    )
    import rclpy
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from tstbi_ros.ros.nodes import EXIT_USAGE, install_stop_handlers, node_class, spin_nodes

    rclpy.init(args=["tstbi-launch"], signal_handler_options=SignalHandlerOptions.NO)
    install_stop_handlers()
    nodes = []
    executor = MultiThreadedExecutor()
    try:
        for spec in config.nodes:
            overrides = [Parameter(k, value=v) for k, v in spec.parameters.items()]
            try:
                nodes.append(
                    node_class(spec.kind)(
                        node_name=spec.name,
                        namespace=spec.namespace or None,
                        parameter_overrides=overrides,
                    )
                )
            except Exception as exc:
                print(
                    f"[launch] node {spec.label} ({spec.kind}) failed to start: {exc}",
                    file=sys.stderr,
                )
                return EXIT_USAGE
        required = [n for n, spec in zip(nodes, config.nodes, strict=True) if spec.required]
        return spin_nodes(nodes, executor, required=required)
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
