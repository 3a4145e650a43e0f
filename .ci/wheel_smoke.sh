#!/usr/bin/env bash
# The package as a user installs it: build the wheel, install it (not editable) into a fresh venv and
# run the commands from outside the source tree, so nothing is imported from the checkout.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$repo/.venv/bin/python" -m pip wheel "$repo" --no-deps --quiet --wheel-dir "$work/dist" 2>"$work/build.err"
# A packaging warning (a data folder setuptools would leave out, a deprecated metadata form) is shown, not hidden.
grep -h "Warning:" "$work/build.err" || true
"${PYTHON:-python3.11}" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install --quiet -c "$repo/${COPILOT_BENCH_CONSTRAINTS:-constraints.txt}" "$work"/dist/*.whl
cd "$work"
export MUJOCO_GL="${MUJOCO_GL:-egl}" COPILOT_BENCH_DATA="$work/data"
cb="$work/venv/bin/copilot-bench"
# Every module of the checkout imports from the installed wheel, not only those the commands below reach.
(cd "$repo" && find benchmark baselines -name '*.py' -not -path '*/__pycache__/*') >"$work/modules.txt"
"$work/venv/bin/python" - "$work/modules.txt" <<'PY'
import importlib, sys, sysconfig
site = sysconfig.get_paths()["purelib"]
paths = open(sys.argv[1]).read().split()
names = [p[:-3].replace("/", ".").removesuffix(".__init__") for p in paths]
for name in names:
    where = importlib.import_module(name).__file__
    if not where.startswith(site):
        sys.exit(f"{name} imported from {where}, not from the installed wheel in {site}")
print(f"{len(names)} modules import from {site}")
PY
"$cb" ls adapters
"$cb" generate data=synth_tiny workers=2 >/dev/null
shipped="$repo/leaderboards/synth_small/cpu/results/copilot_3d_st-root-rgb-map.model.pt"
folder="$("$cb" evaluate "$shipped" data=synth_tiny subset=all bootstrap.replicates=50 paths.runs="$work/runs" | tail -n 1)"
"$cb" score "$folder" data=synth_tiny subset=all bootstrap.replicates=50 >"$work/score.txt"
head -n 2 "$work/score.txt"
"$cb" run model=prior data=synth_tiny protocol=smoke paths.runs="$work/runs" bootstrap.replicates=50 | tail -n 1
echo "wheel smoke test passed: $(ls "$work"/dist)"
