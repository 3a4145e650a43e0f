"""Publishing results into a board folder: collecting result files, copying each with its artifacts
(predictions, KL terms, weights, decision) checked against the hashes its result recorded."""
from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from benchmark.atomic import atomic_write_bytes
from benchmark.errors import BenchmarkError
from benchmark.results.runs import ARTIFACT_NAMES
from benchmark.results.schema import RESULT_FILE, ResultRecord, artifact_bytes, load_result
from benchmark.results.table_specs import RowKey

#: A board folder's published closed-loop results (``<data>/<protocol>/avoidance/*.json``) and the table
#: made from them (``benchmark.avoid.report.publish_avoidance``); the board's README shows the table.
AVOIDANCE_DIR = "avoidance"
AVOIDANCE_TABLE = "avoidance.md"
#: A board folder's published results and the artifacts beside them (``benchmark.results.runs.ARTIFACT_NAMES``).
RESULTS_DIR = "results"


def board_folder(leaderboards_root: Path, dataset: str, protocol: str) -> Path:
    """A board's folder, ``<root>/<dataset>/<protocol>/``: its results, tables, avoidance and studies."""
    return leaderboards_root / dataset / protocol


def collect_results(sources: Sequence[Path]) -> list[Path]:
    """Result files under ``sources``: run folders' ``result.json`` (recursively) and
    ``leaderboards/<dataset>/<protocol>/results/*.json``; a file source is taken as is."""
    found: set[Path] = set()
    for source in sources:
        if source.is_file():
            found.add(source.resolve())
        elif source.is_dir():
            found.update(p.resolve() for p in source.rglob(RESULT_FILE))
            decision = ARTIFACT_NAMES["decision"].format(row="")      # a published decision is no result
            found.update(p.resolve() for p in source.rglob("results/*.json") if not p.name.endswith(decision))
        else:
            raise BenchmarkError(f"result source {source} does not exist "
                                 "(give run folders, leaderboards or result files)")
    return sorted(found)


def publish_result(result_file: Path, leaderboard_root: Path) -> Path:
    """Copy one result to ``<root>/<dataset>/<protocol>/results/<row-key>__<split>.json``."""
    return _publish(load_result(result_file), leaderboard_root)


def publish_results(result_files: Sequence[Path], leaderboard_root: Path) -> list[Path]:
    """Publish several runs' results; two different runs for one (row, split) are an error
    naming both, since they share one leaderboard file and the later would silently win."""
    records = load_results(result_files)
    for group in group_results(records).values():
        index_results(group)
    return [_publish(r, leaderboard_root) for r in records]




def _publish(record: ResultRecord, leaderboard_root: Path) -> Path:
    source = Path(record.source)
    row = RowKey.of(record).text
    folder = board_folder(leaderboard_root, record.data.name, record.protocol) / RESULTS_DIR
    target = folder / f"{row}__{record.split.name}.json"
    if target.resolve() != source.resolve():
        for kind, artifact in record.artifacts.items():
            # the bytes checked against the recorded hash are the bytes published
            data = artifact_bytes(source.parent / artifact["file"], artifact["sha256"], source=record.source)
            atomic_write_bytes(folder / ARTIFACT_NAMES[kind].format(row=row, split=record.split.name), data)
        atomic_write_bytes(target, source.read_bytes())
    return target


def load_results(result_files: Sequence[Path]) -> list[ResultRecord]:
    """Each file once, in path order (deterministic output)."""
    return [load_result(Path(p)) for p in sorted({str(p) for p in result_files})]


def group_results(records: list[ResultRecord]) -> dict[tuple[str, str], list[ResultRecord]]:
    """Records by (dataset name, protocol): the unit that shares tables and a leaderboard folder."""
    groups: dict[tuple[str, str], list[ResultRecord]] = defaultdict(list)
    for r in records:
        groups[(r.data.name, r.protocol)].append(r)
    return groups


def check_comparable(records: list[ResultRecord]) -> None:
    first = records[0]
    for r in records[1:]:
        if r.data.labels_hash != first.data.labels_hash:
            raise BenchmarkError(
                f"results of dataset {first.data.name!r} disagree on labels_hash: {first.data.labels_hash} "
                f"({first.source}) vs {r.data.labels_hash} ({r.source}); they cannot share a table"
            )
    by_split: dict[str, ResultRecord] = {}
    for r in records:
        seen = by_split.setdefault(r.split.name, r)
        if seen.split.sha256 != r.split.sha256:
            raise BenchmarkError(
                f"results for split {r.split.name!r} come from different split files: sha256 {seen.split.sha256} "
                f"({seen.source}) vs {r.split.sha256} ({r.source}); they cannot share a table"
            )


def index_results(records: list[ResultRecord]) -> dict[tuple[RowKey, str], ResultRecord]:
    index: dict[tuple[RowKey, str], ResultRecord] = {}
    for r in records:
        slot = (RowKey.of(r), r.split.name)
        seen = index.setdefault(slot, r)
        if seen.run_id != r.run_id:
            raise BenchmarkError(
                f"two results for row {slot[0].text} on {slot[1]}: run {seen.run_id} ({seen.source}) and "
                f"run {r.run_id} ({r.source}); keep one (publish_result replaces a leaderboard entry)"
            )
    return index
