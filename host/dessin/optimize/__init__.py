"""Suggesting a pose: the objective T + D + Q, the search space, the methods
that minimise it, the report's measures and the benchmark."""
