"""Joint-space control: the computed-torque law and the reference it tracks."""
