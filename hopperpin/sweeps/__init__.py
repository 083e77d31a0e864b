"""Sweeps: many runs of a spec into one table, and the robustness maps."""
