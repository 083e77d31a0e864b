"""Files for other tools: the MJCF export and a run's output folder."""
