# Where datasets, runs and generated leaderboards live (override e.g. paths.data=/scratch/copilot).
data: ${oc.env:COPILOT_BENCH_DATA,data}
runs: runs
leaderboards: leaderboards
# Where a fine-tuning protocol (protocol=paper) looks for each adapter's standard pretrained file
# when model.init is unset (docs/adapters.md, "Pretrained weights").
pretrained: ${oc.env:COPILOT_BENCH_PRETRAINED,pretrained}
