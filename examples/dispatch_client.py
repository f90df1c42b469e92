"""A dispatch-side client of the tstbi_ros safety node: what a dispatch system does with it.

- subscribes to ``/speed_advisory`` with the QoS the safety node offers (reliable,
  transient local, depth 1, a 1 s liveliness lease), so that joining late it gets the advisory
  in force at once and learns within a second when no live safety node is left;
- asks ``/safety/get_advisory`` on start (the same advisory, by request);
- on a STOP, acknowledges it with its sequence number through ``/safety/acknowledge_stop``
  once the operator has cleared the line (here: ``--ack-after`` seconds after the STOP, retried
  every second while the node refuses, e.g. while the ground still moves);
- with ``--keys DIR`` (the run's key folder, or one holding this operator's key and the
  train's safety key): verifies each advisory's tag (one that does not verify is reported,
  ``unauthenticated``, and must be taken as STOP) and signs its acknowledgements with
  ``operator-NAME.key``;
- prints one JSON object per event on standard output.

Run beside a running pipeline (same ROS_DOMAIN_ID)::

    python examples/dispatch_client.py --ack-after 5 --timeout 60 \
        --keys out/demo/keys --operator dispatch

Discovery stays on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

SERVICE_WAIT_S = 5.0  # say once when the safety node's service is not there after this long


def emit(event: str, **fields) -> None:
    clean = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v)
        for k, v in fields.items()
    }
    print(json.dumps({"event": event, "t": round(time.time(), 3), **clean}), flush=True)


def level_name(level: int) -> str:
    """SpeedAdvisory.level by its name in the message (an unknown code as its number)."""
    from tstbi_ros.codes import AdvisoryLevel

    return AdvisoryLevel(level).name if level in set(AdvisoryLevel) else str(level)


def advisory_fields(a) -> dict:
    return {
        "sequence": int(a.sequence),
        "level": level_name(int(a.level)),
        "target_speed_kmh": float(a.target_speed_mps) * 3.6,
        "latched": bool(a.latched),
        "reason": a.reason,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--node", default="/safety", help="the safety node's name (services)")
    ap.add_argument("--topic", default="/speed_advisory")
    ap.add_argument("--operator", default="dispatch-example")
    ap.add_argument("--ack-after", type=float, default=math.inf, help="acknowledge a STOP (s)")
    ap.add_argument("--timeout", type=float, default=60.0, help="exit after this long (s)")
    ap.add_argument(
        "--exit-after-release", action="store_true", help="exit once a STOP was released"
    )
    ap.add_argument("--keys", default="", help="key folder: verify advisories, sign acks")
    ap.add_argument("--train", default="T1", help="the train whose advisories are verified")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from tstbi_ros.ros.auth import MessageAuth

    auth = MessageAuth(args.keys)
    operator_key = f"operator:{args.operator}"
    if auth.enabled and not auth.can_sign(operator_key):
        print(f"error: {args.keys} has no key {operator_key!r}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy.duration import Duration
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )
    from tstbi_msgs.msg import SpeedAdvisory
    from tstbi_msgs.srv import AcknowledgeStop, GetAdvisory

    rclpy.init()
    node = rclpy.create_node("dispatch_client")
    # the publisher's QoS: a subscriber asking for more (e.g. a shorter lease) would not match
    qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
        liveliness=LivelinessPolicy.AUTOMATIC,
        liveliness_lease_duration=Duration(seconds=1.0),
    )
    state = {
        "stop": None,
        "stop_seen_at": math.nan,
        "next_ack": math.nan,
        "released": False,
        "alive": False,  # a live advisory publisher was seen
        "lost": False,  # ... and then none was left
    }

    def on_advisory(a) -> None:
        state["alive"] = True  # a writer exists (its liveliness event may come later)
        bad = auth.problem(a, expected=f"safety:{args.train}", channel=args.topic)
        if bad:  # not the safety node's: what it says is not known, so it is a STOP
            emit("unauthenticated", problem=bad, **advisory_fields(a))
            return
        emit("advisory", **advisory_fields(a))
        if int(a.level) == SpeedAdvisory.STOP and a.latched:
            if state["stop"] != int(a.sequence):
                state["stop"], state["stop_seen_at"] = int(a.sequence), time.monotonic()
                state["next_ack"] = state["stop_seen_at"] + args.ack_after
        elif state["stop"] is not None and not a.latched:
            state["stop"] = None

    def on_liveliness(info) -> None:
        if info.alive_count > 0:
            state["alive"] = True
        elif state["alive"]:
            state["lost"] = True
            emit("safety_node_lost", note="no live advisory publisher: treat as STOP")

    node.create_subscription(
        SpeedAdvisory,
        args.topic,
        on_advisory,
        qos,
        event_callbacks=SubscriptionEventCallbacks(liveliness=on_liveliness),
    )
    get = node.create_client(GetAdvisory, f"{args.node}/get_advisory")
    ack = node.create_client(AcknowledgeStop, f"{args.node}/acknowledge_stop")

    def call(client, request, timeout: float = 5.0):
        future = client.call_async(request)
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
        return future.result() if future.done() else None

    start = time.monotonic()
    end = start + args.timeout
    asked, said_no_service = False, False
    try:
        while time.monotonic() < end and not state["lost"]:
            rclpy.spin_once(node, timeout_sec=0.05)
            if not asked and get.service_is_ready():
                asked = True
                got = call(get, GetAdvisory.Request())
                if got is not None:
                    emit("in_force", valid=bool(got.valid), **advisory_fields(got.advisory))
            elif not asked and not said_no_service and time.monotonic() - start > SERVICE_WAIT_S:
                said_no_service = True  # (a replayed bag has advisories and no service)
                emit("no_service", service=f"{args.node}/get_advisory")
            if state["stop"] is not None and time.monotonic() >= state["next_ack"]:
                sequence = state["stop"]
                request = AcknowledgeStop.Request(operator_id=args.operator, sequence=sequence)
                auth.sign(request, operator_key)  # (unauthenticated: left unsigned)
                reply = call(ack, request)
                if reply is None:
                    emit("ack_timeout", sequence=sequence)
                    state["next_ack"] = time.monotonic() + 1.0
                    continue
                emit(
                    "ack",
                    sequence=sequence,
                    accepted=bool(reply.accepted),
                    message=reply.message,
                    now=advisory_fields(reply.advisory),
                )
                if reply.accepted:
                    state["stop"], state["released"] = None, True
                    if args.exit_after_release:
                        break
                else:
                    state["next_ack"] = time.monotonic() + 1.0  # still moving: ask again
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if state["lost"]:
        print(
            f"error: the safety node is gone (no live writer on {args.topic}): treat as STOP",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
