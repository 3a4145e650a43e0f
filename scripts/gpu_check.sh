#!/usr/bin/env bash
# The GPU check (issue 10): one prepared script for a machine with an NVIDIA GPU, under 8 minutes
# on a current card. It has not run on a GPU yet (leaderboards/runtime.md says where it has).
#   1. a CUDA build of torch: the interpreter's own when it sees a GPU, else one installed into
#      .venv-gpu from the PyTorch index (TORCH_INDEX, default the CUDA 12.4 wheels);
#   2. the project's other dependencies that are missing, from PyPI or, offline, from the wheels
#      in the folder $WHEELS (pip download them on a machine with a network);
#   3. synth_tiny, generated (MuJoCo, headless EGL; GL_DEBS: a folder of .deb packages with the
#      EGL/OpenGL libraries to unpack first on a machine that lacks them);
#   4. 304 steps (19 epochs x 16 batches of 2) of protocol=paper_scratch's recipe (AdamW, warm-up
#      + cosine) on copilot_4d_stv_full at size=paper with bf16 autocast; synth_tiny is 64 px, so
#      the model sees 4 x 4 patches of 16 px (the paper's 224 px needs a 224 px dataset);
#   5. batch-1 latency of the root-view and six-view copilot_4d_stv_full at paper size (224 px)
#      in fp32, bf16 autocast and torch.compile + bf16 autocast, beside the paper's 0.02 s / 0.12 s
#      on an RTX A5000 (scripts/bench_runtime.py).
# Usage: bash scripts/gpu_check.sh [OUT]      (OUT: $OUT if set, else ./gpu_check)
# Results in OUT: gpu_check.log, runtime_gpu.md (put its table and GPU line into
# leaderboards/runtime.md), train.json and curves.png of the training. Data and runs go to $WORK
# (default: a temporary folder), not OUT.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT_DIR="${1:-${OUT:-gpu_check}}"
mkdir -p "$OUT_DIR"
OUT_DIR="$(cd "$OUT_DIR" && pwd)"
WORK="${WORK:-$(mktemp -d)}"
exec > >(tee "$OUT_DIR/gpu_check.log") 2>&1
started=$SECONDS
step() { printf '\n[gpu_check +%ds] %s\n' "$((SECONDS - started))" "$*"; }
PY="${PYTHON:-python3}"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1

step "1/5 a CUDA build of torch"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || echo "nvidia-smi: not found"
if ! "$PY" -c 'import sys, torch; sys.exit(not torch.cuda.is_available())' 2>/dev/null; then
    [ -x .venv-gpu/bin/python ] || "$PY" -m venv .venv-gpu
    PY=.venv-gpu/bin/python
    "$PY" -m pip install -q torch --index-url "${TORCH_INDEX:-https://download.pytorch.org/whl/cu124}"
fi
"$PY" -c 'import torch; assert torch.cuda.is_available(), "torch sees no CUDA GPU"
print("torch", torch.__version__, "CUDA", torch.version.cuda, "on", torch.cuda.get_device_name(0))'

step "2/5 the project's other dependencies"
mapfile -t missing < <("$PY" - <<'PYEOF'
import re
import tomllib
from importlib import metadata

for requirement in tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]:
    name = re.split(r"[<>=!~ \[;]", requirement, maxsplit=1)[0]
    try:
        metadata.version(name)
    except metadata.PackageNotFoundError:
        print(requirement)
PYEOF
)
if [ "${#missing[@]}" -gt 0 ]; then
    echo "installing: ${missing[*]}"
    "$PY" -m pip install -q ${WHEELS:+--no-index --find-links "$WHEELS"} "${missing[@]}"
fi
if [ -n "${GL_DEBS:-}" ]; then
    for deb in "$GL_DEBS"/*.deb; do dpkg -x "$deb" /; done
    ldconfig
fi

step "3/5 synth_tiny into $WORK/data"
timeout 120 "$PY" -m benchmark.cli generate data=synth_tiny paths.data="$WORK/data" workers=8 | tail -n 3

step "4/5 304 steps of paper_scratch's recipe, copilot_4d_stv_full at size=paper, bf16"
timeout 210 "$PY" -m benchmark.cli run model=copilot_4d_stv_full data=synth_tiny split=unseen_scenes \
    protocol=paper_scratch protocol.image_size=64 protocol.heatmap_sigma=2.0 protocol.batch_size=2 \
    protocol.max_epochs=19 trainer.accelerator=gpu trainer.precision=bf16-mixed \
    paths.data="$WORK/data" paths.runs="$WORK/runs" bootstrap.replicates=200
train_dir=$(dirname "$(find "$WORK/runs" -name train.json -print -quit)")
cp "$train_dir/train.json" "$train_dir/curves.png" "$OUT_DIR/"
"$PY" - "$OUT_DIR/train.json" <<'PYEOF'
import json
import sys

record = json.load(open(sys.argv[1]))
print("train wall s:", record["train_wall_s"], "| samples:", record["train_samples"], "| parameters:",
      record["num_parameters"])
print("convergence:", json.dumps(record["convergence"]))
PYEOF

step "5/5 batch-1 latency at paper size (224 px): fp32, bf16 autocast, torch.compile + bf16"
timeout 240 "$PY" scripts/bench_runtime.py --devices cuda --sizes paper --modes fp32 bf16 compile-bf16 \
    --warmup 3 --repeats 30 --budget-s 15 --out "$OUT_DIR/runtime_gpu.md"

step "done in $((SECONDS - started)) s; results in $OUT_DIR"
