"""Desired task-space paths: shapes, smooth switching between them, and the command language."""
