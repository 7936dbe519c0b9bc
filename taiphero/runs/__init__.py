"""Runs: a run's folder (record), batches of runs (batch) and where they execute
(executors: local processes or a Dask cluster)."""
