"""Libraries' Python logging goes through the node's ROS logger."""

from __future__ import annotations

import logging


class _Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        self.lines.append(("info", text))

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))

    def error(self, text: str) -> None:
        self.lines.append(("error", text))


def test_library_records_and_warnings_reach_the_node_logger():
    from tstbi_ros.ros.pylog import route_python_logging

    ros = _Logger()
    lib = logging.getLogger("obspy.clients.seedlink")
    own = logging.StreamHandler()
    lib.addHandler(own)
    lib.propagate = False
    root = logging.getLogger()
    before = list(root.handlers)
    try:
        handler = route_python_logging(ros)
        lib.warning("network timeout (%s), reconnecting in %ss", 10, 5)
        logging.getLogger("numba").debug("not shown: below INFO")
        logging.getLogger("dask").error("worker lost")
        logging.getLogger("x").info("bad format %d", "not a number")  # must not raise
        import warnings

        warnings.warn("a library's warning", UserWarning, stacklevel=1)
    finally:
        root.removeHandler(handler)
        logging.captureWarnings(False)
        for h in before:
            if h not in root.handlers:
                root.addHandler(h)
    assert ("warning", "obspy.clients.seedlink: network timeout (10), reconnecting in 5s") in (
        ros.lines
    )
    assert own not in lib.handlers and lib.propagate
    assert ("error", "dask: worker lost") in ros.lines
    assert not any("not shown" in t for _, t in ros.lines)
    assert any(k == "info" and t.startswith("x: 'bad format") for k, t in ros.lines), ros.lines
    assert any("py.warnings" in t and "a library's warning" in t for _, t in ros.lines)
