"""Thin rclpy adapters shared by the nodes: parameters, QoS, messages, the loop, main()."""
