"""rosbag2-compatible MCAP bags without ROS: definitions, writer, reader, recovery, replay timing.

Nothing here imports rclpy, so bags can be written, read, repaired and scheduled in tests and
tools that have no ROS graph; the nodes in ``fwgp_ros.nodes`` adapt these to topics.
"""
