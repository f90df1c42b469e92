"""The safety node's services for dispatch: ``get_advisory`` (the advisory in force, signed;
for another train a STOP that says so, never a default-initialised message) and
``acknowledge_stop`` (a latched STOP released when the operator's tag verifies and the
decider finds the ground subsided, with one writer per station)."""

from __future__ import annotations

from tstbi_msgs.srv import AcknowledgeStop, GetAdvisory

from tstbi_ros.ros.convert import not_served_advisory


class DispatchServices:
    """``~/get_advisory`` and ``~/acknowledge_stop`` on the safety node ``node``."""

    def __init__(self, node) -> None:
        self.node = node
        node.create_service(GetAdvisory, "~/get_advisory", self.get_advisory)
        node.create_service(AcknowledgeStop, "~/acknowledge_stop", self.acknowledge_stop)

    def _operator_problem(self, request) -> str:
        """Why an acknowledgement is not taken as the operator's ('' if it is, or the node
        runs unauthenticated): an operator key's tag over the request, a counter above the
        last one of that key (a replay is refused), the operator_id the key's name."""
        if not self.node.auth.enabled:
            return ""
        assert self.node.auth.ring is not None
        operators = tuple(self.node.auth.ring.ids("operator"))
        bad = self.node.auth.problem(request, expected=operators, channel="acknowledge_stop")
        if bad:
            self.node.faults.report("~/acknowledge_stop", request.operator_id or "?", bad)
            return f"not authenticated: {bad}"
        name = request.auth_key_id.split(":", 1)[1]
        if request.operator_id != name:
            return f"operator_id {request.operator_id!r} is not the key's operator {name!r}"
        return ""

    def get_advisory(self, request, response):
        with self.node.lock:
            own = self.node.params["train_id"]
            if request.train_id and request.train_id != own:
                # never a default-initialised advisory (level 0 reads PROCEED): a STOP that
                # says why, for a client that reads the level and not `valid`
                text = (
                    f"no advisory for train {request.train_id!r} here (this node serves {own!r})"
                )
                response.valid = False
                response.message = text
                response.advisory = not_served_advisory(
                    request.train_id, text, self.node.get_clock().now().to_msg()
                )
                self.node.auth.sign(response.advisory, self.node.advisory_key)
                return response
            response.advisory = self.node._advisory_msg(self.node.decider.policy.current)
            response.valid = True  # the node decides from its start (CAUTION, waiting)
            response.message = ""
        return response

    def acknowledge_stop(self, request, response):
        with self.node.lock:
            refused = self._operator_problem(request)
            if refused:
                ok, text, adv = False, refused, None
            else:
                ok, text, adv = self.node.decider.acknowledge(
                    int(request.sequence), request.operator_id, self.node._now()
                )
            self.node.get_logger().info(
                f"acknowledge_stop by {request.operator_id!r} for #{request.sequence}: "
                f"{'accepted' if ok else 'refused'}: {text}"
            )
            if adv is not None:
                self.node._publish(adv)
            response.accepted = ok
            response.message = text
            response.advisory = self.node._advisory_msg(self.node.decider.policy.current)
        return response
