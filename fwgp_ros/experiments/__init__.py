"""Headless experiments: the nodes' core objects composed in one process, no middleware."""
