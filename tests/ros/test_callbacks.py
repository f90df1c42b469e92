"""The callback wrappers keep their callback's arity: rclpy gives the MessageInfo (the writer's
publication sequence number) only to a two-parameter callback, and a timer calls with none."""

from __future__ import annotations

from tstbi_ros.ros.faults import guarded, same_arity, takes_info


class _Node:
    error = None

    def fail_safe(self, text: str) -> None:
        self.failed = text


def test_wrappers_keep_none_one_or_two_parameters():
    seen = []
    timer = guarded(_Node(), "timer", lambda: seen.append("tick"))
    message = guarded(_Node(), "/a", lambda m: seen.append(m))
    with_info = guarded(_Node(), "/b", lambda m, info: seen.append((m, info)))
    timer()
    message("m")
    with_info("m", {"publication_sequence_number": 3})
    assert seen == ["tick", "m", ("m", {"publication_sequence_number": 3})]
    assert not takes_info(timer) and not takes_info(message) and takes_info(with_info)
    assert takes_info(same_arity(lambda m, i: None, lambda *a: None))


def test_a_failing_callback_drives_the_fail_safe_once():
    node = _Node()

    def boom(msg, info):
        raise ValueError("bad")

    guarded(node, "/gm", boom)("m", {})
    assert "unexpected ValueError in the /gm callback: bad" in node.failed
