"""Benchmarks run by the ``casadi-am bench-*`` commands."""
