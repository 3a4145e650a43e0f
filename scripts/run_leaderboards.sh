#!/usr/bin/env bash
# Every training behind the committed leaderboards (Tables 1 and 2 under protocol=cpu, both splits,
# on synth_small — joints named at 0.5, as that board was made — and on synth_scenes, the default
# tier, with the joint decision fitted on val), then the tables. Finished runs are reused, so an interrupted
# invocation continues where it stopped (add resume=true if a training was cut mid-way).
set -euo pipefail
cd "$(dirname "$0")/.."
bench=".venv/bin/copilot-bench"
"$bench" run experiment=paper_table1 data=synth_small protocol=cpu joint_decision=fixed "$@"
"$bench" run experiment=paper_table2 data=synth_small protocol=cpu joint_decision=fixed "$@"
"$bench" run experiment=paper_table1 data=synth_scenes protocol=cpu "$@"
"$bench" run experiment=paper_table2 data=synth_scenes protocol=cpu "$@"
"$bench" tables
