"""fwgp_ros: task-space tracking control with learned forward models (Bócsi et al., ICRA 2012)."""
