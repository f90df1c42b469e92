"""Who wrote a message: what rclpy says of its writer, and the writers the graph lists.

Jazzy's rclpy gives a two-parameter subscription callback a MessageInfo whose
``publication_sequence_number`` counts per writer (1, 2, 3, ... for each), but no writer GID;
the graph lists each topic's writers with their node names and endpoint GIDs (see
``../shared/notes/security.md``). A receiver tells two writers apart by the sequence numbers
(``groundmotion.station_input``), and names them from the graph.
"""

from __future__ import annotations


def writer_seq(info) -> int | None:
    """The message's publication sequence number, None where rclpy gives none."""
    if isinstance(info, dict):
        value = info.get("publication_sequence_number")
        return None if value is None else int(value)
    return None


def endpoint_gid_hex(gid) -> str:
    """An endpoint GID as hex: the RTPS GUID's 16 bytes (participant prefix, then entity id;
    two writers of one process differ in the last four)."""
    return bytes(gid)[:16].hex()


def writers_of(node, topic: str) -> dict[str, str]:
    """The writers of ``topic`` the graph knows, but ``node``'s own: endpoint GID -> node
    name and GID (the name reads ``_NODE_NAME_UNKNOWN_`` until discovery has it)."""
    out = {}
    for w in node.get_publishers_info_by_topic(topic):
        if w.node_name == node.get_name() and w.node_namespace == node.get_namespace():
            continue
        gid = endpoint_gid_hex(w.endpoint_gid)
        out[gid] = f"{w.node_namespace.rstrip('/')}/{w.node_name} (gid {gid})"
    return out


def describe_writers(node, topic: str) -> str:
    """Every writer of ``topic`` the graph knows: node name and endpoint GID."""
    return ", ".join(writers_of(node, topic).values()) or "none in the graph"
