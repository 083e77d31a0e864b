"""A run's whole description: the configuration, its overrides, TOML, the scenarios."""
