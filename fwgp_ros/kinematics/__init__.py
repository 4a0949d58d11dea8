"""Analytic kinematics of the Barrett WAM, the ground truth the learned models are checked against."""
