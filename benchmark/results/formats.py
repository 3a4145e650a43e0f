"""How a number looks in a table: display digits, the two placeholders, and LaTeX escaping.

Every generated table (``tables``, ``claims``) formats through these, so a cell reads the same in
each of them.
"""
from __future__ import annotations

from benchmark.metrics import PERCENT, metric_info

#: A cell with no result behind it (no run, or a result written before the metric existed).
MISSING = "—"
#: A cell whose metric is undefined on its windows (e.g. no positive window), or two results unpaired.
UNDEFINED = "n/a"


def digits(metric: str) -> str:
    """The display format of a value in display units: percent with one decimal, nats with two."""
    return ".1f" if metric_info(metric).unit == PERCENT else ".2f"


def tex_escape(text: str) -> str:
    for char, repl in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#"),
                       ("—", "--"), ("Δ", r"$\Delta$"), ("−", "-"), (">", r"$>$")):
        text = text.replace(char, repl)
    return text
