"""The engine: the integrators, the readable reference, the compiled front, what a run
records, its results, and the simulators of one and of N hoppers."""
