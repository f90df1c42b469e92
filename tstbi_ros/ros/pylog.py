"""Python ``logging`` (and the warnings it captures) of the libraries a node uses (ObsPy,
numba, dask) into the node's ROS logger: one log stream, with the node's name, level and
time, instead of raw lines among the ROS logs."""

from __future__ import annotations

import logging

_ATTACHED = "_tstbi_ros_handler"


class RosLogHandler(logging.Handler):
    """Forwards each record to ``ros_logger`` at the matching severity, prefixed with the
    library's logger name (``obspy.clients.seedlink: ...``)."""

    def __init__(self, ros_logger) -> None:
        super().__init__(logging.INFO)
        self.ros_logger = ros_logger

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = f"{record.name}: {record.getMessage()}"
        except Exception:  # a library's bad format string must not raise in its thread
            text = f"{record.name}: {record.msg!r} {record.args!r}"
        if record.levelno >= logging.ERROR:
            self.ros_logger.error(text)
        elif record.levelno >= logging.WARNING:
            self.ros_logger.warning(text)
        else:
            self.ros_logger.info(text)


def route_python_logging(ros_logger) -> RosLogHandler:
    """Send the root logger's records (INFO and up) and Python warnings to ``ros_logger``;
    replaces a handler set by an earlier call."""
    root = logging.getLogger()
    for h in list(root.handlers):
        if getattr(h, _ATTACHED, False) or isinstance(h, logging.StreamHandler):
            root.removeHandler(h)
    handler = RosLogHandler(ros_logger)
    setattr(handler, _ATTACHED, True)
    root.addHandler(handler)
    root.setLevel(logging.INFO)
    for name in list(logging.Logger.manager.loggerDict):  # libraries that set their own
        lib = logging.getLogger(name)
        for h in list(lib.handlers):
            if isinstance(h, logging.StreamHandler):
                lib.removeHandler(h)
        lib.propagate = True
    logging.captureWarnings(True)
    return handler
