"""Analysis of runs: per-hop metrics, return maps, fixed points and multipliers."""
