"""Benchmark scripts refuse bad arguments before any measuring starts."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_bench_adapters_names_an_unknown_configuration():
    out = subprocess.run([sys.executable, "scripts/bench_adapters.py", "--only", "4d_full nope"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 2
    assert "unknown configuration(s) '4d_full nope'; valid: '4d_full cpu default'" in out.stderr
