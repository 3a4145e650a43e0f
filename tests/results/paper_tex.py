"""Parse the verbatim paper tables (fixtures/paper_tables.tex) into (table, row, split, metric) -> value."""
from __future__ import annotations

import re
from pathlib import Path

from benchmark.results.schema import SPLITS
from benchmark.results.table_specs import TABLES

FIXTURE = Path(__file__).parent / "fixtures" / "paper_tables.tex"
_NUMBER = re.compile(r"^\d+\.\d+$")


def _numbers(line: str) -> list[float]:
    cells = [re.sub(r"\\textbf\{([^}]*)\}", r"\1", c).strip() for c in line.rstrip().removesuffix("\\\\").split("&")]
    return [float(c) for c in cells if _NUMBER.match(c)]


def parse_paper_tables(path: Path = FIXTURE) -> dict[tuple[str, str, str, str], float]:
    blocks = re.findall(r"% table: (\w+)\n(\\begin\{tabular\}.*?\\end\{tabular\})", path.read_text(), flags=re.S)
    specs = {t.name: t for t in TABLES if t.paper}  # the paper publishes no gated table
    values: dict[tuple[str, str, str, str], float] = {}
    for name, body in blocks:
        spec = specs[name]
        data = body.split("\\midrule", 1)[1]
        rows = [_numbers(line) for line in data.splitlines() if line.rstrip().endswith("\\\\")]
        rows = [r for r in rows if r]
        assert len(rows) == len(spec.rows), (name, len(rows))
        for row, numbers in zip(spec.rows, rows):
            assert len(numbers) == len(spec.metrics) * len(SPLITS), (name, row, numbers)
            columns = [(s, m) for s in SPLITS for m in spec.metrics]
            for (split, metric), value in zip(columns, numbers):
                values[(name, row.key.text, split, metric)] = value
    assert sorted(specs) == sorted(n for n, _ in blocks)
    return values
