"""Simulation kernels and helpers: the fixed-step integrator, signals, metrics."""

__all__ = []
