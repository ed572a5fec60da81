"""Running trainings: one run's episode log and thread share, many runs as a sweep (in
processes or on Ray)."""
