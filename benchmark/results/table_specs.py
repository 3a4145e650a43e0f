"""The rows and tables of the paper a board reproduces, as data: which runs fill each row, which
metrics each table shows, and the paper's published numbers (``paper_reference.csv``)."""
from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from importlib import resources

from benchmark.results.formats import MISSING
from benchmark.results.runs import row_key
from benchmark.results.schema import SPLITS, ResultRecord

PAPER_REFERENCE = "paper_reference.csv"
PRIOR_MODEL = "prior"
#: Why the prior's joint scores are a floor, not a model's (its F1 beats every model on synth_small).
PRIOR_NOTE = ("Prior (floor): input-blind; its Col is the majority class, its joint columns always name the "
              "joint set with the best training F1@4/6/10 (docs/metrics.md, Reading F1@N).")
#: The paper's model: the reference of the paired-difference pictures.
REFERENCE_ROW = "copilot_4d_stv_full-all-rgb-map"


@dataclass(frozen=True, kw_only=True)
class RowKey:
    """Which runs fill a table row: adapter name, views ("root"/"all"/"a+b"), modality, map head."""

    model: str
    views: str
    modality: str
    map: bool

    @property
    def text(self) -> str:
        """File-name-safe key, e.g. ``copilot_4d_stv_full-all-rgb-map``."""
        return row_key(self.model, self.views, self.modality, self.map)

    @staticmethod
    def of(record: ResultRecord) -> RowKey:
        m = record.model
        return RowKey(model=m.name, views=m.views_key, modality=m.modality, map=m.map)


@dataclass(frozen=True, kw_only=True)
class Row:
    key: RowKey
    labels: tuple[str, ...]


@dataclass(frozen=True, kw_only=True)
class TableSpec:
    name: str
    caption: str
    label_headers: tuple[str, ...]
    rows: tuple[Row, ...]
    metrics: tuple[str, ...]
    #: Whether the paper published these metrics (a "paper" row under each measured row).
    paper: bool = True
    #: An extra preamble line saying what the metrics are.
    note: str = ""
    #: Metrics whose paired difference against the paper's model (``REFERENCE_ROW``) follows each split's cells.
    paired: tuple[str, ...] = ()


def _key(model: str, views: str, modality: str, map_on: bool) -> RowKey:
    return RowKey(model=model, views=views, modality=modality, map=map_on)


BASELINE_ROWS: tuple[Row, ...] = (
    Row(key=_key("time2col", "root", "rgb", True), labels=("Time2Col", "Root", "-")),
    Row(key=_key("copilot_3d_st", "root", "rgb", True), labels=("COPILOT", "Root", "3D ST")),
    Row(key=_key("copilot_3d_st", "all", "rgb", True), labels=("COPILOT", "All", "3D ST")),
    Row(key=_key("copilot_4d_stv_div", "all", "rgb", True), labels=("COPILOT", "All", "4D STV Div")),
    Row(key=_key("copilot_4d_stv_full", "all", "rgb", True), labels=("COPILOT", "All", "4D STV Full")),
)
ABLATION_ROWS: tuple[Row, ...] = (
    Row(key=_key("copilot_3d_st", "root", "rgb", False), labels=("Root", "RGB", "no")),
    Row(key=_key("copilot_3d_st", "root", "rgb", True), labels=("Root", "RGB", "yes")),
    Row(key=_key("copilot_4d_stv_full", "all", "rgb", False), labels=("All", "RGB", "no")),
    Row(key=_key("copilot_4d_stv_full", "all", "rgb", True), labels=("All", "RGB", "yes")),
    Row(key=_key("copilot_4d_stv_full", "all", "depth", True), labels=("All", "Depth", "yes")),
)
GATED_ROWS: tuple[Row, ...] = tuple(
    Row(key=r.key, labels=(*r.labels, "RGB", "yes")) for r in BASELINE_ROWS
) + (
    Row(key=_key("copilot_3d_st", "root", "rgb", False), labels=("COPILOT", "Root", "3D ST", "RGB", "no")),
    Row(key=_key("copilot_4d_stv_full", "all", "rgb", False), labels=("COPILOT", "All", "4D STV Full", "RGB", "no")),
    Row(key=_key("copilot_4d_stv_full", "all", "depth", True),
        labels=("COPILOT", "All", "4D STV Full", "Depth", "yes")),
)
_BASE = ("Method", "Views", "Attention")
_ABL = ("Views", "Modality", "Map")


def _resolutions(kind: str) -> tuple[str, ...]:
    return tuple(f"{kind}@{n}" for n in (4, 6, 10))


TABLES: tuple[TableSpec, ...] = (
    TableSpec(name="headline", caption="Headline: every reference row, detection and localization",
              label_headers=(*_BASE, "Modality", "Map"), rows=GATED_ROWS,
              metrics=("col_acc", "col_auroc", "f1@4", "kl"),
              paper=False, note="The numbers a reader looks at first, col AUROC (in %) included, which the paper's "
                                "tables lack; Tables 1-2 and the supplement give every metric beside the paper's."),
    TableSpec(name="table1", caption="Table 1: comparison with baselines", label_headers=_BASE,
              rows=BASELINE_ROWS, metrics=("col_acc", *_resolutions("f1"), "kl")),
    TableSpec(name="table2", caption="Table 2: ablation study", label_headers=_ABL,
              rows=ABLATION_ROWS, metrics=("col_acc", "f1@10")),
    TableSpec(name="supp_base_prec", caption="Supplement: baselines, precision", label_headers=_BASE,
              rows=BASELINE_ROWS, metrics=_resolutions("prec")),
    TableSpec(name="supp_base_rec", caption="Supplement: baselines, recall", label_headers=_BASE,
              rows=BASELINE_ROWS, metrics=_resolutions("rec")),
    TableSpec(name="supp_ablation_f1", caption="Supplement: ablation, F1", label_headers=_ABL,
              rows=ABLATION_ROWS, metrics=_resolutions("f1")),
    TableSpec(name="supp_ablation_prec", caption="Supplement: ablation, precision", label_headers=_ABL,
              rows=ABLATION_ROWS, metrics=_resolutions("prec")),
    TableSpec(name="supp_ablation_rec", caption="Supplement: ablation, recall", label_headers=_ABL,
              rows=ABLATION_ROWS, metrics=_resolutions("rec")),
    TableSpec(name="supp_gated", caption="Supplement: gated by the predicted collision (secondary metrics)",
              label_headers=(*_BASE, "Modality", "Map"), rows=GATED_ROWS,
              metrics=(*(f"gated_{k}@{n}" for n in (4, 6, 10) for k in ("prec", "rec", "f1")), "gated_kl"),
              paper=False,
              note="g = gated, as deployed: a window whose predicted col is below 0.5 predicts no joint and no map "
                   "(its P/R/F1 are 0, its maps score the uniform map's KL); same windows and maps as the "
                   "headline metrics (docs/metrics.md). The paper publishes no gated numbers."),
)


#: The metrics of the "other models" table (rows no paper table lists: plug-ins, submissions).
OTHER_METRICS: tuple[str, ...] = ("col_acc", "col_auroc", "f1@4", "f1@10", "kl")
OTHER_PAIRED: tuple[str, ...] = ("col_acc", "col_auroc")
OTHER_NOTE = ("Rows no paper table lists (plug-in adapters, submissions); Package = the distribution and version "
              "the adapter's code came from (— : none recorded, e.g. a submission). Δ = the paired difference from "
              f"the paper's model ({REFERENCE_ROW}) on the same windows, with its 95 % paired-bootstrap interval "
              "(n/a: the two results cannot be paired).")


def _package(records: Sequence[ResultRecord]) -> str:
    code = next((r.settings.get("adapter_code") for r in records if r.settings.get("adapter_code")), None)
    if not code or not code.get("distribution"):
        return MISSING
    return f"{code['distribution']} {code.get('version') or ''}".strip()


def other_models_spec(index: dict[tuple[RowKey, str], ResultRecord]) -> TableSpec | None:
    """The table of every row with a result that no paper table lists (None when there is none)."""
    listed = {row.key for spec in TABLES for row in spec.rows}
    keys = sorted({k for k, _ in index if k not in listed and k.model != PRIOR_MODEL}, key=lambda k: k.text)
    if not keys:
        return None
    rows = []
    for key in keys:
        records = [index[(key, s)] for s in SPLITS if (key, s) in index]
        rows.append(Row(key=key, labels=(key.model, key.views, key.modality, "yes" if key.map else "no",
                                         _package(records), f"{records[0].model.num_parameters:,}")))
    return TableSpec(name="other_models", caption="Other models", rows=tuple(rows), metrics=OTHER_METRICS,
                     label_headers=("Model", "Views", "Modality", "Map", "Package", "Params"), paper=False,
                     note=OTHER_NOTE, paired=OTHER_PAIRED)



@cache
def paper_reference() -> dict[tuple[str, str, str, str], float]:
    """(table, row key, split, metric) -> the paper's number, in the paper's units (%, KL raw)."""
    text = resources.files("benchmark.results").joinpath(PAPER_REFERENCE).read_text()
    return {(r["table"], r["row"], r["split"], r["metric"]): float(r["value"])
            for r in csv.DictReader(io.StringIO(text))}
