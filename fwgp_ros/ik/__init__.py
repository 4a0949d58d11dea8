"""Inverse kinematics: joint configurations that bring a forward model to a task-space target."""
