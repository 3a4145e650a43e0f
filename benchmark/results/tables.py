"""The paper's tables (1, 2 and the supplement's P/R/F1 tables) from result files only.

Results are grouped by (dataset name, protocol) into ``out_root/<dataset>/<protocol>/``;
each table is written as Markdown, LaTeX and CSV, with the paper's published number in a
"paper" row under each measured row, and the PR/reliability plots beside them. Output is
deterministic (sorted inputs, no timestamps) so regenerating is byte-for-byte identical.

Choices (see docs/metrics.md):
- Results of one group must share the dataset's labels hash and, per split, the split
  file's sha256; otherwise the numbers are not comparable and building fails naming both
  hashes and files.
- Two results for the same (row, split) are an error unless they have the same run_id
  (the same run found twice, e.g. in its run folder and in a leaderboard) — silently
  picking one would hide a rerun. Publishing runs checks this among the runs too (two seeds
  of one row would otherwise overwrite one leaderboard file); a published run replaces the
  leaderboard's older entry for its row.
- The ``prior`` floor row matches the ``prior`` adapter whatever its views/modality/map.
"""
from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from benchmark.atomic import atomic_write_bytes
from benchmark.constants import SPLIT_SHORT, SPLIT_TITLE
from benchmark.errors import BenchmarkError
from benchmark.metrics import metric_info
from benchmark.results import forest, html, plots
from benchmark.results.formats import MISSING, UNDEFINED, digits, tex_escape
from benchmark.results.publish import (
    AVOIDANCE_TABLE,
    check_comparable,
    group_results,
    index_results,
    load_results,
)
from benchmark.results.replicates import interval_kind
from benchmark.results.schema import SPLITS, ResultRecord
from benchmark.results.table_specs import (
    PRIOR_MODEL,
    PRIOR_NOTE,
    REFERENCE_ROW,
    TABLES,
    Row,
    RowKey,
    TableSpec,
    other_models_spec,
    paper_reference,
)


def _reference(index: dict[tuple[RowKey, str], ResultRecord], split: str) -> ResultRecord | None:
    """The paper's model's result on ``split``, which the paired columns subtract."""
    return next((r for (k, s), r in index.items() if k.text == REFERENCE_ROW and s == split), None)


def _paired_numbers(record: ResultRecord | None, reference: ResultRecord | None,
                    metric: str) -> tuple[float, float, float] | None:
    """``record − reference`` on ``metric`` in display units (diff, ci_low, ci_high); None when either is
    missing or the two cannot be paired."""
    from benchmark.results.replicates import paired_difference, pairing_problem

    if record is None or reference is None or pairing_problem(record, reference, metric) is not None:
        return None
    d, scale = paired_difference(record, reference, metric), metric_info(metric).scale
    return scale * d.diff, scale * d.ci_low, scale * d.ci_high


def _paired_cell(record: ResultRecord | None, reference: ResultRecord | None, metric: str) -> str:
    numbers = _paired_numbers(record, reference, metric)
    if numbers is None:
        return MISSING if record is None or reference is None else UNDEFINED
    diff, low, high = numbers
    fmt = digits(metric)
    return f"{diff:+{fmt}} [{low:+{fmt}}, {high:+{fmt}}]"


def _prior_rows(index: dict[tuple[RowKey, str], ResultRecord]) -> tuple[Row, ...]:
    keys = sorted({k for k, _ in index if k.model == PRIOR_MODEL}, key=lambda k: k.text)
    return tuple(Row(key=k, labels=(f"Prior ({k.views}, {k.modality})" if len(keys) > 1 else "Prior (floor)",))
                 for k in keys)


def _format(metric: str, value: float | None) -> str:
    if value is None:
        return UNDEFINED
    return f"{metric_info(metric).scale * value:{digits(metric)}}"


def _cell(record: ResultRecord | None, metric: str) -> str:
    if record is None or metric not in record.metrics:  # no run, or a result written before the metric existed
        return MISSING
    m = record.metrics.get(metric)
    if m is None:
        return UNDEFINED
    if m.ci_low is None or m.ci_high is None:
        return _format(metric, m.value)
    return f"{_format(metric, m.value)} [{_format(metric, m.ci_low)}, {_format(metric, m.ci_high)}]"


def _wall(record: ResultRecord | None) -> str:
    if record is None:
        return MISSING
    parts = [t for t in (record.timing.train_wall_s, record.timing.eval_wall_s) if t is not None]
    return f"{sum(parts):.0f}" if parts else UNDEFINED


@dataclass(frozen=True, kw_only=True)
class _Line:
    labels: tuple[str, ...]
    source: str
    cells: tuple[str, ...]


def _lines(spec: TableSpec, index: dict[tuple[RowKey, str], ResultRecord]) -> list[_Line]:
    paper = paper_reference()
    width = len(spec.label_headers)
    references = {split: _reference(index, split) for split in SPLITS}
    lines = []
    for row in (*spec.rows, *_prior_rows(index)):
        labels = row.labels + ("",) * (width - len(row.labels))
        measured: list[str] = []
        published: list[str] = []
        for split in SPLITS:
            record = index.get((row.key, split))
            measured += [_cell(record, m) for m in spec.metrics]
            measured += [_paired_cell(record, references[split], m) for m in spec.paired] + [_wall(record)]
            published += [
                f"{paper[(spec.name, row.key.text, split, m)]:{digits(m)}}"
                if (spec.name, row.key.text, split, m) in paper else MISSING
                for m in spec.metrics
            ] + [""] * len(spec.paired) + [""]
        lines.append(_Line(labels=labels, source="measured", cells=tuple(measured)))
        if spec.paper and row.key.model != PRIOR_MODEL:
            lines.append(_Line(labels=("",) * width, source="paper", cells=tuple(published)))
    return lines


def _headers(spec: TableSpec) -> list[str]:
    titles = [*(metric_info(m).title for m in spec.metrics), *(f"Δ{metric_info(m).title}" for m in spec.paired),
              "Wall s"]
    return [*spec.label_headers, "Source", *(f"{t} ({SPLIT_SHORT[s]})" for s in SPLITS for t in titles)]


def _preamble(spec: TableSpec, records: list[ResultRecord]) -> list[str]:
    first = records[0]
    hashes = {r.split.name: r.split.sha256 for r in records}
    paper = "'paper' rows: the published numbers (COPILOT, ICCV 2023). " if spec.paper else ""
    return [
        f"Dataset `{first.data.name}` (labels {first.data.labels_hash[:12]}), protocol `{first.protocol}`; "
        + "; ".join(f"{SPLIT_SHORT[s]} = {SPLIT_TITLE[s]} (split {hashes[s][:12]})" for s in SPLITS if s in hashes)
        + ".",
        f"Cells: value [95 % {interval_kind(records)}]; Col, Prec, Rec, F1 in %, KL raw. "
        f"{paper}{MISSING} = no result, {UNDEFINED} = undefined. "
        "Wall s = train + eval seconds of the run.",
        *([PRIOR_NOTE] if any(r.model.name == PRIOR_MODEL for r in records) else []),
        *([spec.note] if spec.note else []),
    ]


def _markdown(spec: TableSpec, lines: list[_Line], records: list[ResultRecord]) -> str:
    headers = _headers(spec)
    out = [f"## {spec.caption}", "", *_preamble(spec, records), "", "| " + " | ".join(headers) + " |",
           "|" + "---|" * len(headers)]
    for line in lines:
        cells = [*line.labels, line.source, *line.cells]
        if line.source == "paper":
            cells = [f"*{c}*" if c else c for c in cells]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _latex(spec: TableSpec, lines: list[_Line]) -> str:
    width = len(spec.label_headers) + 1
    group = len(spec.metrics) + len(spec.paired) + 1
    cols = "l" * width + ("|" + "c" * group) * len(SPLITS)
    split_heads = " & ".join(f"\\multicolumn{{{group}}}{{c}}{{{tex_escape(SPLIT_TITLE[s])}}}" for s in SPLITS)
    metric_heads = " & ".join(tex_escape(t) for t in [*(metric_info(m).title for m in spec.metrics),
                                                        *(f"Δ{metric_info(m).title}" for m in spec.paired),
                                                        "Wall s"] * len(SPLITS))
    out = [
        f"% {spec.caption} (generated by benchmark.results.tables; do not edit)",
        f"\\begin{{tabular}}{{{cols}}}", "\\toprule",
        f"\\multicolumn{{{width}}}{{c}}{{}} & {split_heads} \\\\",
        " & ".join(tex_escape(h) for h in (*spec.label_headers, "Source")) + f" & {metric_heads} \\\\",
        "\\midrule",
    ]
    for line in lines:
        cells = [tex_escape(c) for c in (*line.labels, line.source, *line.cells)]
        if line.source == "paper":
            cells = [f"\\textit{{{c}}}" if c else c for c in cells]
        out.append(" & ".join(cells) + " \\\\")
    out += ["\\bottomrule", "\\end{tabular}"]
    return "\n".join(out) + "\n"


def _csv(spec: TableSpec, index: dict[tuple[RowKey, str], ResultRecord]) -> str:
    """Long format, display units (% or raw KL), measured and paper values side by side."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["table", "row", "split", "metric", "value", "ci_low", "ci_high", "paper", "wall_s", "run_id"])
    references = {split: _reference(index, split) for split in SPLITS}
    paper = paper_reference()
    scale = {m: metric_info(m).scale for m in spec.metrics}
    for row in (*spec.rows, *_prior_rows(index)):
        for split in SPLITS:
            record = index.get((row.key, split))
            for m in spec.metrics:
                mv = record.metrics.get(m) if record else None
                nums = [None if mv is None else getattr(mv, f) for f in ("value", "ci_low", "ci_high")]
                wall = _wall(record)
                writer.writerow([
                    spec.name, row.key.text, split, m,
                    *("" if v is None else f"{scale[m] * v:.6g}" for v in nums),
                    paper.get((spec.name, row.key.text, split, m), ""),
                    "" if wall in (MISSING, UNDEFINED) else wall,
                    record.run_id if record else "",
                ])
            for m in spec.paired:
                numbers = _paired_numbers(record, references[split], m)
                nums = [""] * 3 if numbers is None else [f"{v:.6g}" for v in numbers]
                writer.writerow([spec.name, row.key.text, split, f"diff_vs_{REFERENCE_ROW}:{m}", *nums, "", "",
                                 record.run_id if record else ""])
    return buffer.getvalue()


def _plot_rows(index: dict[tuple[RowKey, str], ResultRecord]) -> list[forest.PlotRow]:
    """Every row with a result, in table order (then priors, then rows no table lists), with the
    paper's numbers of the forest metrics (the first table that has one: Table 1 before the supplement)."""
    keys: list[RowKey] = []
    for key in [*(row.key for spec in TABLES for row in spec.rows), *(r.key for r in _prior_rows(index)),
                *sorted({k for k, _ in index}, key=lambda k: k.text)]:
        if key not in keys and any((key, s) in index for s in SPLITS):
            keys.append(key)
    paper = paper_reference()
    rows = []
    for key in keys:
        results = {s: index[(key, s)] for s in SPLITS if (key, s) in index}
        published = {}
        for split in SPLITS:
            for metric in forest.FOREST_METRICS:
                hits = [paper[(t.name, key.text, split, metric)] for t in TABLES
                        if (t.name, key.text, split, metric) in paper]
                if hits:
                    published[(split, metric)] = hits[0]
        rows.append(forest.PlotRow(label=plots.row_label(next(iter(results.values()))), key=key.text, results=results,
                                   paper=published, prior=key.model == PRIOR_MODEL))
    return rows


def _caption(stem: str) -> str:
    """What a picture shows, from its file stem (``forest_f1_4``, ``paired_unseen_scenes``, ``pr_…``)."""
    kind, _, rest = stem.partition("_")
    if kind == "forest":
        metric = next(m for m in forest.FOREST_METRICS if forest.stem(m) == rest)
        return f"Forest plot: {metric_info(metric).title} of every model row, both splits"
    title = SPLIT_TITLE[rest].lower()
    return {"paired": f"Paired differences against the paper's model ({REFERENCE_ROW}), {title}",
            "pr": f"Precision-recall curves of col, {title}",
            "reliability": f"Reliability diagram of col, {title}"}[kind]


def _page_table(spec: TableSpec, lines: list[_Line], records: list[ResultRecord]) -> html.PageTable:
    groups: list[list[tuple[str, ...]]] = []
    for line in lines:
        cells = (*line.labels, line.source, *line.cells)
        if line.source == "paper":
            groups[-1].append(cells)
        else:
            groups.append([cells])
    return html.PageTable(name=spec.name, caption=spec.caption,
                          notes=tuple(n.replace("`", "") for n in _preamble(spec, records)),
                          headers=tuple(_headers(spec)), numeric_from=len(spec.label_headers) + 1,
                          groups=tuple(tuple(g) for g in groups))


def _protocol_text(name: str) -> str | None:
    conf = resources.files("benchmark") / "conf" / "protocol" / f"{name}.yaml"
    return conf.read_text() if conf.is_file() else None


def _facts(records: list[ResultRecord]) -> tuple[tuple[str, str], ...]:
    def distinct(values: Sequence[object]) -> str:
        return ", ".join(sorted({str(v) for v in values}))

    facts = [("dataset", f"{records[0].data.name} (version {distinct([r.data.version for r in records])})"),
             ("dataset hash", distinct([r.data.dataset_hash for r in records])),
             ("labels hash", distinct([r.data.labels_hash for r in records])),
             ("frames hash", distinct([r.data.frames_hash for r in records]))]
    for split in SPLITS:
        chosen = [r for r in records if r.split.name == split]
        if chosen:
            facts.append((f"split {SPLIT_SHORT[split]} = {SPLIT_TITLE[split]}",
                          f"{chosen[0].split.file}, subset {chosen[0].split.subset}, sha256 {chosen[0].split.sha256}"))
    facts.append(("git revisions of the runs", distinct(
        [f"{(r.provenance.git_revision or 'no git checkout')[:12]}{' (dirty)' if r.provenance.git_dirty else ''}"
         for r in records])))
    return tuple(facts)


def _page_group(dataset: str, protocol: str, tables: list[html.PageTable], records: list[ResultRecord],
                pictures: list[Path], out_root: Path, has_reference: bool) -> html.PageGroup:
    notes = []
    if not any(p.stem.startswith("paired_") for p in pictures):
        notes.append("No paired-difference picture: " + (
            "it needs bootstrap replicates stored in the result files (curves.bootstrap) of the paper's model and "
            "at least one other row, and results written before copilot-bench stored them have none."
            if has_reference else f"the paper's model ({REFERENCE_ROW}) has no result here."))
    return html.PageGroup(
        dataset=dataset, protocol=protocol, facts=_facts(records), protocol_text=_protocol_text(protocol),
        notes=tuple(notes), tables=tuple(tables),
        pictures=tuple(html.PageLink(href=p.relative_to(out_root).as_posix(), text=_caption(p.stem)) for p in pictures),
        results=tuple(html.PageLink(href=f"{dataset}/{protocol}/results/{RowKey.of(r).text}__{r.split.name}.json",
                                    text=f"{RowKey.of(r).text} on {r.split.name} (run {r.run_id})") for r in records),
    )


def _claims(index: dict[tuple[RowKey, str], ResultRecord], folder: Path) -> tuple[list[Path], html.PageTable]:
    """``claims.{md,tex,csv}`` (benchmark.results.claims) and the page's table of them."""
    from benchmark.results import claims

    by_split = {split: claims.judge_claims({k.text: r for (k, s), r in index.items() if s == split})
                for split in SPLITS}
    table = claims.rows(by_split, SPLIT_TITLE)
    headline = {SPLIT_TITLE[s]: claims.summary(c) for s, c in by_split.items()}
    files = []
    for suffix, text in (("md", claims.markdown(table, headline)), ("tex", claims.latex(table)),
                         ("csv", claims.csv_text(by_split))):
        path = folder / f"claims.{suffix}"
        atomic_write_bytes(path, text.encode())
        files.append(path)
    page = html.PageTable(name="claims", caption=claims.CAPTION,
                          notes=(claims.NOTE, *(f"{s}: {t}" for s, t in headline.items())),
                          headers=claims.HEADERS, numeric_from=3, groups=tuple((row,) for row in table))
    return files, page


AVOIDANCE_INTRO = ("## Closed-loop avoidance\n\nShare of the originally colliding test walks each controller "
                   "setting avoids in the simulator (docs/avoid.md); rows on `val` are where settings are chosen.\n")


def _board_readme(folder: Path, records: list[ResultRecord]) -> Path:
    """``README.md`` of a board folder: its facts, the headline, claims and avoidance tables, and every
    file beside it, from the files already written (so no number in it is copied by hand)."""
    first = records[0]
    lines = [f"# Board: {first.data.name} / protocol {first.protocol}", "",
             "Generated by `copilot-bench tables` from the result files in [results/](results/); do not edit.", ""]
    lines += [f"- {name}: {value}" for name, value in _facts(records)]
    lines += ["", (folder / "headline.md").read_text(), (folder / "claims.md").read_text()]
    if (folder / AVOIDANCE_TABLE).is_file():
        lines += [AVOIDANCE_INTRO, (folder / AVOIDANCE_TABLE).read_text()]
    lines += ["## Every table and picture", ""]
    lines += [f"- [{p.name}]({p.name})" for p in sorted(folder.iterdir()) if p.is_file() and p.name != "README.md"]
    path = folder / "README.md"
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())
    return path


def build_tables(result_files: Sequence[Path], out_root: Path) -> list[Path]:
    """Write every table (md, tex, csv) and the pictures for each (dataset, protocol), and the
    page ``out_root/index.html`` over all of them; return the paths.

    The page links each result as its leaderboard copy (``publish_result``'s path)."""
    if not result_files:
        raise BenchmarkError("no result files to build tables from (see collect_results)")
    written: list[Path] = []
    pages: list[html.PageGroup] = []
    for (dataset, protocol), group in sorted(group_results(load_results(result_files)).items()):
        check_comparable(group)
        index = index_results(group)
        folder = out_root / dataset / protocol
        unique = sorted(index.values(), key=lambda r: (RowKey.of(r).text, r.split.name))
        page_tables = []
        other = other_models_spec(index)
        for spec in (*TABLES, *((other,) if other else ())):
            lines = _lines(spec, index)
            for suffix, text in (("md", _markdown(spec, lines, unique)), ("tex", _latex(spec, lines)),
                                 ("csv", _csv(spec, index))):
                path = folder / f"{spec.name}.{suffix}"
                atomic_write_bytes(path, text.encode())
                written.append(path)
            page_tables.append(_page_table(spec, lines, unique))
        claim_files, claim_table = _claims(index, folder)
        written += claim_files
        page_tables.append(claim_table)
        rows = _plot_rows(index)
        pictures = forest.write_comparisons(rows, REFERENCE_ROW, folder) + plots.write_plots(unique, folder)
        written += pictures
        written.append(_board_readme(folder, unique))
        pages.append(_page_group(dataset, protocol, page_tables, unique, pictures, out_root,
                                 has_reference=any(r.key == REFERENCE_ROW for r in rows)))
    written.append(html.write_page(pages, out_root))
    return written
