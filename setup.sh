#!/usr/bin/env bash
# One-command set-up for a fresh machine with Python 3.11: a venv in .venv with everything.
# torch is pinned to the CPU build through constraints.txt; to bring your own torch build
# (e.g. CUDA), point COPILOT_BENCH_CONSTRAINTS at your own constraints file.
set -euo pipefail
cd "$(dirname "$0")"
PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null || PYTHON=python3
CONSTRAINTS="${COPILOT_BENCH_CONSTRAINTS:-constraints.txt}"
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -c "$CONSTRAINTS" -e '.[test]'
.venv/bin/python -c "import torch, mujoco, lightning; print('copilot-bench ready: torch', torch.__version__, '| mujoco', mujoco.__version__, '| lightning', lightning.__version__)"
