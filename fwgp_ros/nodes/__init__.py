"""The rclpy nodes: thin adapters from topics and parameters to the ROS-free core objects."""
