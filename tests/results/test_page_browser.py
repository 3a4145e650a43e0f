"""The leaderboard page in a real headless Chromium: load it, sort a column by clicking its
header, take a screenshot, and check the order (Debian's ``chromium``; .ci/run installs it)."""
from __future__ import annotations

import json
import struct
from pathlib import Path

import pytest

from benchmark.results.tables import build_tables
from tests.results.browser import Browser, find_chromium
from tests.results.result_factory import result_dict

CHROMIUM = find_chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium on PATH: `apt-get install chromium` (Debian's package; .ci/run installs it)"
)
TABLE = "#synth-tiny-cpu-table1-table"
#: Table 1's "Col (M)": three label columns and the source column come first.
COL_M = f"{TABLE} thead th:nth-child(5)"


def _results(folder: Path) -> list[Path]:
    """Table 1 rows with distinct Col values, one row without a result (Time2Col), and the prior."""
    rows = [("copilot_4d_stv_full", "all", 0.5), ("copilot_3d_st", "all", 0.7), ("copilot_4d_stv_div", "all", 0.2),
            ("copilot_3d_st", "root", 0.6), ("prior", "all", 0.1)]
    paths = []
    for model, views, value in rows:
        path = folder / f"{model}-{views}" / "result.json"
        path.parent.mkdir(parents=True)
        path.write_text(json.dumps(result_dict(model=model, views=views, value=value)))
        paths.append(path)
    return paths


def _order(browser: Browser) -> list[list[str]]:
    """Each row group of Table 1 as [method, views, attention, Col (M), the sources of its rows...]."""
    return browser.evaluate(
        f"Array.prototype.map.call(document.querySelector('{TABLE}').tBodies, function (group) {{"
        " var cells = group.rows[0].cells; var out = [cells[0].textContent, cells[1].textContent,"
        " cells[2].textContent, cells[4].textContent];"
        " Array.prototype.forEach.call(group.rows, function (r) { out.push(r.cells[3].textContent); });"
        " return out; })"
    )


@pytest.fixture
def browser(tmp_path: Path):
    browser = Browser(CHROMIUM, tmp_path / "profile")
    yield browser
    browser.close()


def test_sorting_a_column_in_chromium(tmp_path: Path, browser: Browser) -> None:
    build_tables(_results(tmp_path / "runs"), tmp_path / "out")
    browser.load((tmp_path / "out" / "index.html").as_uri())
    assert browser.evaluate("document.title") == "copilot-bench leaderboards"
    assert browser.evaluate(f"document.querySelector('{COL_M}').textContent") == "Col (M)"
    unsorted = _order(browser)
    assert [r[3] for r in unsorted] == ["—", "60.0 [55.0, 65.0]", "70.0 [65.0, 75.0]", "20.0 [15.0, 25.0]",
                                        "50.0 [45.0, 55.0]", "10.0 [5.0, 15.0]"]  # table order

    browser.click(COL_M)
    ascending = _order(browser)
    assert browser.evaluate(f"document.querySelector('{COL_M}').getAttribute('aria-sort')") == "ascending"
    assert [r[3].split()[0] for r in ascending] == ["10.0", "20.0", "50.0", "60.0", "70.0", "—"]
    assert [r[:3] for r in ascending][:2] == [["Prior (floor)", "", ""], ["COPILOT", "All", "4D STV Div"]]

    browser.click(COL_M)
    descending = _order(browser)
    assert browser.evaluate(f"document.querySelector('{COL_M}').getAttribute('aria-sort')") == "descending"
    assert [r[3].split()[0] for r in descending] == ["70.0", "60.0", "50.0", "20.0", "10.0", "—"]  # missing stays last
    # every measured row keeps its paper row under it (the prior has none)
    assert all(r[4:] == (["measured"] if r[0].startswith("Prior") else ["measured", "paper"]) for r in descending)
    assert descending[0][:3] == ["COPILOT", "All", "3D ST"]

    shot = browser.screenshot(tmp_path / "sorted.png")
    header = shot.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n" and struct.unpack(">II", header[16:24]) == (1400, 1000)
