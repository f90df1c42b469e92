"""Message authentication without ROS: key folders (``keys``) and HMAC-SHA256 tags with
monotonic counters (``tags``). The ROS adapter (``tstbi_ros.ros.auth``) serialises a message
and hands the bytes here."""
