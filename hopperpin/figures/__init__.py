"""Figures: the paper's, a sweep's and the robustness maps (matplotlib, lazily)."""
