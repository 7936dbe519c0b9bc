"""Runs: a run's folder (record), batches of runs (batch) and where they execute
(executors: local processes or a Dask cluster)."""

# runs of one condition simulated together as the worlds of one batch: a condition's
# 31 runs in one simulation (scenario one: 14 % more robot-seconds a second on a core
# than 16 worlds); results do not depend on it
WORLDS = 32
