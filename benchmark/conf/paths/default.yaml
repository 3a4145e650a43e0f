# Where datasets, runs and generated leaderboards live (override e.g. paths.data=/scratch/copilot).
data: ${oc.env:COPILOT_BENCH_DATA,data}
runs: runs
leaderboards: leaderboards
