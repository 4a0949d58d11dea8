"""MuJoCo models of the Barrett WAM and the simulator that stands in for the real arm."""
