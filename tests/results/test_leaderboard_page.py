"""The committed leaderboard rebuilds byte for byte from its result files, and its page is whole:
self-contained, every table sortable, every picture and result file a link that resolves."""
from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path

import pytest

from benchmark.results.publish import collect_results
from benchmark.results.table_specs import TABLES
from benchmark.results.tables import build_tables
from tests.results.result_factory import result_dict

ROOT = Path(__file__).parents[2]
BOARD = ROOT / "leaderboards"
#: Text outputs must match the committed bytes; PNG bytes depend on the matplotlib release, so
#: they are checked for determinism elsewhere (test_forest, test_tables_command) and for existence here.
TEXT_SUFFIXES = (".md", ".tex", ".csv", ".html")


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path]]:
    """A copy of the committed leaderboards, rebuilt in place from its result files (a fresh clone's `tables`)."""
    board = tmp_path_factory.mktemp("clone") / "leaderboards"
    shutil.copytree(BOARD, board)
    return board, build_tables(collect_results([board]), board)


def test_committed_leaderboard_regenerates_byte_for_byte(rebuilt: tuple[Path, list[Path]]) -> None:
    board, written = rebuilt
    texts = [p for p in written if p.suffix in TEXT_SUFFIXES]
    assert board / "index.html" in texts
    for path in texts:
        committed = BOARD / path.relative_to(board)
        assert committed.is_file(), f"{committed} is not committed: run copilot-bench tables and commit it"
        assert path.read_bytes() == committed.read_bytes(), f"{committed} differs from what tables writes"
    for path in written:
        assert (BOARD / path.relative_to(board)).is_file(), path


def test_page_is_self_contained_and_every_link_resolves(rebuilt: tuple[Path, list[Path]]) -> None:
    board, _ = rebuilt
    page = (board / "index.html").read_text()
    assert not re.search(r"https?://|//cdn|<link |<script src", page)  # nothing from the network
    links = [html.unescape(x) for x in re.findall(r'(?:href|src)="([^"#][^"]*)"', page)]
    pictures = [x for x in links if x.endswith(".png")]
    results = [x for x in links if x.endswith(".json")]
    assert len(results) == len(collect_results([board])) > 0      # every result; a published decision is none
    assert {Path(x).name for x in pictures} >= {"forest_col_acc.png", "forest_kl.png", "pr_unseen_scenes.png",
                                                 "reliability_unseen_motions.png"}
    for link in links:
        assert (board / link).is_file(), link
    boards = sorted({p.parent.relative_to(board).as_posix() for p in board.glob("*/*/results")})
    assert boards == ["synth_scenes/cpu", "synth_small/cpu"]
    for prefix in (b.replace("/", "-") for b in boards):
        for name in (*(spec.name for spec in TABLES), "claims"):
            assert f'id="{prefix}-{name}-table"' in page
    assert page.count('<table class="sortable"') == len(boards) * (len(TABLES) + 1)   # every table, and the claims
    first = json.loads(collect_results([board])[0].read_text())
    for value in (*(first["data"][k] for k in ("dataset_hash", "labels_hash", "frames_hash")),
                  first["split"]["sha256"]):
        assert value in page, value
    assert "<pre># The default protocol" in page and "max_epochs: 12" in page


def test_a_protocol_this_copilot_bench_lacks_is_named_not_shown(tmp_path: Path) -> None:
    path = tmp_path / "run" / "result.json"
    path.parent.mkdir()
    path.write_text(json.dumps(result_dict(protocol="their_gpu_recipe")))
    build_tables([path], tmp_path / "out")
    page = (tmp_path / "out" / "index.html").read_text()
    assert "<code>their_gpu_recipe</code> is not a protocol of this copilot-bench." in page and "<pre>" not in page
