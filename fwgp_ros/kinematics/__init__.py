"""Analytic WAM kinematics: the ground truth the learned models are checked against."""
