"""The analysis of runs: statistics of confirmatory comparisons."""
