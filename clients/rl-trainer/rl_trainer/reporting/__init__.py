"""Reports over finished runs: tables, learning curves, the results page, the schedule report."""
