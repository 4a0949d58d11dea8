"""Learned forward models x = g(θ): kernels, the sparse online GP, its model files (pure numpy)."""
