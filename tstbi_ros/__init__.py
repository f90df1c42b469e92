"""tstbi_ros: online train-slab track-bridge interaction under earthquake, on ROS 2 Jazzy.

Layers, from the leaves up (a module imports only from the layers below its own; the contract
is import-linter's, in ``pyproject.toml``): the leaves (``codes``, the message codes as enums;
``bag``, rosbag2/MCAP files; ``security``; ``datafiles``); ``criteria`` (limit sets, the
crossing rate), ``groundmotion`` (records, processing, synthetic and spatially varying
motions, live feeds, on-site alerts) and ``control`` (train braking); ``model`` (the TSTBI
model and its streaming engine); ``randomvib`` (PEM); ``safety`` (indices, reliability, the
decision loop, look-ahead) - all without ROS -; ``ros`` (thin rclpy nodes, launcher,
recorder, player); the drivers (``simulate``, ``replay``, ``report``, ``pipeline``,
``evaluate``, ``bench``); ``demo``; ``commands`` and ``cli``.
All quantities are SI (ROS REP 103) unless a name says otherwise.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tstbi_ros")  # pyproject.toml is the one source
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "unknown"

from tstbi_ros.numba_cache import use_kernel_cache

use_kernel_cache()  # before any module with compiled kernels is imported
