"""``leaderboards/index.html``: one static page with every table, picture and result file.

The page is self-contained: its style and the column sorting are inline, nothing is fetched
from the network; pictures and result files are relative links to the files beside it in the
leaderboard tree (committed together, so the page works from a clone, a file browser or any
static host). It is built from the same lines as the Markdown tables, deterministically, so it
regenerates byte for byte like them.

Sorting: a click on a column header (or Enter on it) sorts the table by that column,
ascending first, then descending; numeric columns sort by the cell's leading number (the
point estimate), with cells that have none (— no result, n/a undefined) last either way. A
measured row and the "paper" row under it sort together.
"""
from __future__ import annotations

from dataclasses import dataclass
from html import escape
from pathlib import Path

from benchmark.atomic import atomic_write_bytes

INDEX_FILE = "index.html"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1400px; padding: 0 1em; color: #222; }
div.wide { overflow-x: auto; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.45em; text-align: left; white-space: nowrap; }
table.sortable th { cursor: pointer; background: #f2f2f2; user-select: none; }
table.sortable th[aria-sort=ascending]::after { content: " \\25B2"; }
table.sortable th[aria-sort=descending]::after { content: " \\25BC"; }
tr.paper td { color: #777; font-style: italic; }
tbody { border-bottom: 2px solid #ccc; }
figure { display: inline-block; margin: 0.5em; vertical-align: top; max-width: 100%; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
pre { background: #f7f7f7; padding: 0.6em; overflow-x: auto; }
code { font-size: 0.95em; }
""".strip()

_SCRIPT = """
(function () {
  function key(group, col, numeric) {
    var text = group.rows[0].cells[col].textContent.trim();
    if (!numeric) { return text; }
    var value = parseFloat(text);
    return isNaN(value) ? null : value;
  }
  function sortBy(table, header, col) {
    var numeric = header.getAttribute("data-type") === "num";
    var ascending = header.getAttribute("aria-sort") !== "ascending";
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) { h.removeAttribute("aria-sort"); });
    header.setAttribute("aria-sort", ascending ? "ascending" : "descending");
    var groups = Array.prototype.slice.call(table.tBodies);
    groups.sort(function (a, b) {
      var x = key(a, col, numeric), y = key(b, col, numeric);
      if (x === null || y === null) { return (x === null) - (y === null); }
      var order = numeric ? x - y : x.localeCompare(y);
      return ascending ? order : -order;
    });
    groups.forEach(function (group) { table.appendChild(group); });
  }
  Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (header, col) {
      header.addEventListener("click", function () { sortBy(table, header, col); });
      header.addEventListener("keydown", function (event) {
        if (event.key === "Enter") { sortBy(table, header, col); }
      });
    });
  });
})();
""".strip()


@dataclass(frozen=True, kw_only=True)
class PageTable:
    """One table: its header cells, and row groups (a measured row, then its paper row if any)."""

    name: str
    caption: str
    notes: tuple[str, ...]
    headers: tuple[str, ...]
    #: Index of the first numeric column (label and source columns come before it).
    numeric_from: int
    groups: tuple[tuple[tuple[str, ...], ...], ...]


@dataclass(frozen=True, kw_only=True)
class PageLink:
    """A relative link (from the page) with its text."""

    href: str
    text: str


@dataclass(frozen=True, kw_only=True)
class PageGroup:
    """Everything the page shows for one (dataset, protocol)."""

    dataset: str
    protocol: str
    facts: tuple[tuple[str, str], ...]
    protocol_text: str | None
    #: What the reader should know about this group's pictures (e.g. why one is missing).
    notes: tuple[str, ...]
    tables: tuple[PageTable, ...]
    pictures: tuple[PageLink, ...]
    results: tuple[PageLink, ...]

    @property
    def anchor(self) -> str:
        return f"{self.dataset}-{self.protocol}"


def _table(group: PageGroup, table: PageTable) -> list[str]:
    out = [f'<h4 id="{escape(group.anchor)}-{escape(table.name)}">{escape(table.caption)}</h4>']
    out += [f"<p>{escape(note)}</p>" for note in table.notes]
    out.append('<div class="wide">')
    out.append(f'<table class="sortable" id="{escape(group.anchor)}-{escape(table.name)}-table">')
    numeric = ' data-type="num"'
    heads = "".join(f'<th scope="col" tabindex="0"{numeric if i >= table.numeric_from else ""}>{escape(h)}</th>'
                    for i, h in enumerate(table.headers))
    out.append(f"<thead><tr>{heads}</tr></thead>")
    for rows in table.groups:
        out.append("<tbody>")
        for i, cells in enumerate(rows):
            css = ' class="paper"' if i else ""
            out.append(f"<tr{css}>" + "".join(f"<td>{escape(c)}</td>" for c in cells) + "</tr>")
        out.append("</tbody>")
    out += ["</table>", "</div>"]
    return out


def _group(group: PageGroup) -> list[str]:
    out = [f'<section id="{escape(group.anchor)}">',
           f"<h2>Dataset <code>{escape(group.dataset)}</code>, protocol <code>{escape(group.protocol)}</code></h2>",
           "<h3>Data and splits</h3>", "<table>"]
    out += [f"<tr><th scope=\"row\">{escape(k)}</th><td><code>{escape(v)}</code></td></tr>" for k, v in group.facts]
    out += ["</table>", "<h3>Protocol</h3>"]
    if group.protocol_text is None:
        out.append(f"<p><code>{escape(group.protocol)}</code> is not a protocol of this copilot-bench.</p>")
    else:
        out.append("<p>As configured in this copilot-bench "
                   f"(<code>benchmark/conf/protocol/{escape(group.protocol)}.yaml"
                   "</code>). Result files record the protocol's name only: a result made at an earlier git revision "
                   "(listed above) was trained under that revision's version of this file.</p>")
        out.append(f"<pre>{escape(group.protocol_text)}</pre>")
    out.append("<h3>Tables</h3>")
    out.append("<p>Click a column header to sort by it (again to reverse).</p>")
    for table in group.tables:
        out += _table(group, table)
    out.append("<h3>Pictures</h3>")
    out += [f"<p>{escape(note)}</p>" for note in group.notes]
    out += [f'<figure><a href="{escape(p.href)}"><img src="{escape(p.href)}" alt="{escape(p.text)}" loading="lazy"></a>'
            f"<figcaption>{escape(p.text)}</figcaption></figure>" for p in group.pictures]
    out.append("<h3>Result files</h3>")
    out.append("<p>Every number above comes from these files.</p><ul>")
    out += [f'<li><a href="{escape(r.href)}">{escape(r.text)}</a></li>' for r in group.results]
    out += ["</ul>", "</section>"]
    return out


def render_page(groups: list[PageGroup]) -> str:
    """The page's HTML (deterministic: no timestamps, inputs in the given order)."""
    out = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
           '<meta name="viewport" content="width=device-width, initial-scale=1">',
           "<title>copilot-bench leaderboards</title>", f"<style>\n{_STYLE}\n</style>", "</head>", "<body>",
           "<h1>copilot-bench leaderboards</h1>",
           "<p>Written by <code>copilot-bench tables</code> from the result files listed below, and nothing else. "
           "Cells: value [95 % bootstrap interval; each table's note says what it resampled]; Col, Prec, Rec, F1 and "
           "AUROC in %, KL in nats.</p>",
           "<nav><ul>"]
    out += [f'<li><a href="#{escape(g.anchor)}">{escape(g.dataset)} / {escape(g.protocol)}</a></li>' for g in groups]
    out.append("</ul></nav>")
    for group in groups:
        out += _group(group)
    out += [f"<script>\n{_SCRIPT}\n</script>", "</body>", "</html>"]
    return "\n".join(out) + "\n"


def write_page(groups: list[PageGroup], out_root: Path) -> Path:
    """Write ``out_root/index.html`` atomically."""
    path = out_root / INDEX_FILE
    atomic_write_bytes(path, render_page(groups).encode())
    return path
