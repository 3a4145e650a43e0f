"""The package layers of docs/architecture.md, checked on the source: no package imports one above it
(imports inside functions and ``TYPE_CHECKING`` blocks count), no cycle between packages of one layer,
the adapters stay on the contract, and the table in the docs is this one."""
from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The one definition of the layers, lowest first: (name, packages). A package is a sub-package or
#: top-level module of ``benchmark``; ``__init__`` is the root module (the version).
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("facts", ("__init__", "constants", "errors", "atomic", "views", "locking", "memory", "names", "conf")),
    ("contracts", ("contract", "registry", "draw")),
    ("engines", ("sim", "metrics")),
    ("data", ("data",)),
    ("results", ("results",)),
    ("evaluation", ("eval",)),
    ("training", ("train",)),
    ("applications", ("avoid", "video", "profiling", "listing", "validation", "_cli", "cli")),
)
#: ``baselines`` sits beside layer 1: a plug-in adapter needs nothing else, and no harness module imports it.
ADAPTER_IMPORTS = ("constants", "errors", "contract", "registry")
LAYER_OF = {package: number for number, (_, packages) in enumerate(LAYERS) for package in packages}


@dataclass(frozen=True, kw_only=True)
class Import:
    module: str   # the importing module, dotted
    target: str   # the imported module, dotted
    line: int

    def __str__(self) -> str:
        return f"{self.module} imports {self.target} (line {self.line})"


def package_of(module: str) -> str:
    """``benchmark.eval.rescore`` -> ``eval``; ``benchmark`` -> ``__init__``; anything in ``baselines`` ->
    ``baselines``."""
    parts = module.split(".")
    if parts[0] == "baselines":
        return "baselines"
    return parts[1] if len(parts) > 1 else "__init__"


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _targets(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The project modules an import statement names (``from benchmark import x`` names ``benchmark.x``)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if not isinstance(node, ast.ImportFrom):
        return []
    base = node.module or ""
    if node.level:  # relative: from the importing module's package
        anchor = module.split(".")[: len(module.split(".")) - node.level + (1 if is_package else 0)]
        base = ".".join([*anchor, *([base] if base else [])])
    if base in ("benchmark", "baselines"):
        return [f"{base}.{a.name}" if (ROOT / base / a.name).exists() or (ROOT / base / f"{a.name}.py").exists()
                else base for a in node.names]
    return [base]


def project_imports() -> list[Import]:
    """Every import of a ``benchmark``/``baselines`` module by one of them, at any depth of the code."""
    found = []
    for path in sorted([*ROOT.glob("benchmark/**/*.py"), *ROOT.glob("baselines/**/*.py")]):
        module = _module_name(path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            for target in _targets(node, module, path.name == "__init__.py"):
                if target.split(".")[0] in ("benchmark", "baselines"):
                    found.append(Import(module=module, target=target, line=node.lineno))
    return found


def _layer(package: str) -> str:
    number = LAYER_OF[package]
    return f"layer {number} ({LAYERS[number][0]})"


def layer_violations(imports: list[Import]) -> list[str]:
    """What breaks the layers, one line per import: a higher layer, ``baselines`` from the harness, or
    an adapter reaching past the contract."""
    problems = []
    for imp in imports:
        source, target = package_of(imp.module), package_of(imp.target)
        if source == target:
            continue
        if source == "baselines":
            if target not in ADAPTER_IMPORTS:
                problems.append(f"{imp}: adapters may import only benchmark.{', benchmark.'.join(ADAPTER_IMPORTS)}")
        elif target == "baselines":
            problems.append(f"{imp}: the harness may not import the shipped adapters (a plug-in must work alike)")
        elif LAYER_OF[target] > LAYER_OF[source]:
            problems.append(f"{imp}: {source} is in {_layer(source)}, {target} in {_layer(target)} above it")
    return problems


def package_cycles(imports: list[Import]) -> list[list[str]]:
    """Cycles in the graph of imports between packages (same-layer imports are allowed, cycles not)."""
    graph: dict[str, set[str]] = {}
    for imp in imports:
        source, target = package_of(imp.module), package_of(imp.target)
        if source != target:
            graph.setdefault(source, set()).add(target)
    cycles, done = [], set()

    def visit(node: str, path: list[str]) -> None:
        if node in path:
            cycles.append(path[path.index(node):] + [node])
            return
        if node in done:
            return
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, [*path, node])
        done.add(node)

    for node in sorted(graph):
        visit(node, [])
    return cycles


def test_every_package_has_a_layer():
    packages = {package_of(_module_name(p)) for p in ROOT.glob("benchmark/**/*.py")}
    assert sorted(packages - set(LAYER_OF)) == [], "add these packages to LAYERS and docs/architecture.md"


def test_no_package_imports_a_higher_layer():
    problems = layer_violations(project_imports())
    assert not problems, "\n".join(problems)


def test_no_cycle_between_packages():
    cycles = package_cycles(project_imports())
    assert not cycles, "\n".join(" -> ".join(c) for c in cycles)


def test_the_checks_see_imports_inside_functions_and_name_them():
    inner = Import(module="benchmark.results.figures", target="benchmark.train.checkpoint", line=46)
    assert layer_violations([inner]) == [
        "benchmark.results.figures imports benchmark.train.checkpoint (line 46): results is in layer 4 (results), "
        "train in layer 6 (training) above it"]
    assert layer_violations([Import(module="benchmark.eval.rollout", target="baselines.common", line=3)])
    assert layer_violations([Import(module="baselines.common", target="benchmark.data.loader", line=9)])
    tree = ast.parse("def f():\n    from benchmark.train import runner\n")
    assert _targets(tree.body[0].body[0], "benchmark.results.x", False) == ["benchmark.train"]
    assert package_cycles([Import(module="benchmark.cli", target="benchmark.listing", line=1),
                           Import(module="benchmark.listing", target="benchmark.cli", line=1)])


def _doc_table() -> list[tuple[str, set[str]]]:
    """(``n — name``, packages) of each row of the layer table in docs/architecture.md."""
    rows = []
    for line in (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8").splitlines():
        match = re.match(r"\| (\d+ — \w+) \| ([^|]*) \|", line)
        if match:
            rows.append((match.group(1), set(re.findall(r"`([\w.]+)`", match.group(2)))))
    return rows


def test_the_docs_table_is_this_one():
    expected = [(f"{n} — {name}", set(packages)) for n, (name, packages) in enumerate(LAYERS)]
    assert _doc_table() == expected


@pytest.mark.parametrize("n", range(len(LAYERS)))
def test_the_docs_say_what_each_layer_may_import(n):
    row = next(line for line in (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8").splitlines()
               if line.startswith(f"| {n} — "))
    may = row.rstrip(" |").rsplit("|", 1)[1].strip()
    assert may == ("nothing above" if n == 0 else "layer 0" if n == 1 else f"layers 0–{n - 1}")
