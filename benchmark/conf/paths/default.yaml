# Where datasets, runs and generated leaderboards live (override e.g. paths.data=/scratch/copilot).
# ${env_or:VAR,default} (benchmark/conf): $VAR, or the default when VAR is unset or empty.
data: ${env_or:COPILOT_BENCH_DATA,data}
runs: runs
leaderboards: leaderboards
# Where a fine-tuning protocol (protocol=paper) looks for each adapter's standard pretrained file
# when model.init is unset (docs/adapters.md, "Pretrained weights").
pretrained: ${env_or:COPILOT_BENCH_PRETRAINED,pretrained}
