# No experiment tracker: only the CSV metrics in the run directory.
backend: none
