"""tstbi_ros: online train-slab track-bridge interaction under earthquake, on ROS 2 Jazzy.

Subpackages, from the core outwards (a package imports only those before it):
``codes`` (the message codes as enums), ``bag`` (rosbag2/MCAP files), ``groundmotion``
(records, processing, synthetic and spatially varying motions, on-site alerts), ``model``
(the TSTBI model and its streaming engine), ``control`` (train braking), ``safety`` (indices,
reliability, the decision loop, look-ahead) - all without ROS - then ``ros`` (thin rclpy
nodes, launcher, recorder, player), ``pipeline`` and ``demo``, ``bench`` and ``cli``.
All quantities are SI (ROS REP 103) unless a name says otherwise.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tstbi_ros")  # pyproject.toml is the one source
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "unknown"

from tstbi_ros.numba_cache import use_kernel_cache

use_kernel_cache()  # before any module with compiled kernels is imported
