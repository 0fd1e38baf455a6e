"""The package's floors (pyproject ``[tool.importlinter]``) hold, and a break is caught.

``lint-imports`` checks the layer and torch contracts; the cycle check
below walks module-level imports (the ones that run at import time) with
``ast`` and fails on any strongly connected group of two or more modules.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "rigbench"


def _module_name(path: Path, root: Path) -> tuple[str, bool]:
    parts = list(path.relative_to(root).with_suffix("").parts)
    is_pkg = parts[-1] == "__init__"
    return ".".join(parts[:-1] if is_pkg else parts), is_pkg


def module_graph(package: Path) -> dict[str, set[str]]:
    """module -> modules it imports at module level (not inside functions or TYPE_CHECKING blocks)."""
    root = package.parent
    files = {(_module_name(p, root)): p for p in package.rglob("*.py")}
    known = {name for name, _ in files}
    graph: dict[str, set[str]] = {}
    for (name, is_pkg), path in files.items():
        here = name.split(".") if is_pkg else name.split(".")[:-1]
        deps: set[str] = set()
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name in known)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[: len(here) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                if target in known:
                    deps.add(target)
                deps.update(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known)
        deps.discard(name)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of two or more modules (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_level_import_cycle():
    graph = module_graph(PACKAGE)
    assert "rigbench.formats.reading" in graph and graph["rigbench.curation.pipeline"]
    assert cycles(graph) == []


def test_cycle_check_finds_a_cycle(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from .b import x\n")
    (pkg / "b.py").write_text("from . import c\nx = 1\n")
    (pkg / "c.py").write_text("import pkg.a\n\ndef f():\n    from . import b\n")
    assert cycles(module_graph(pkg)) == [["pkg.a", "pkg.b", "pkg.c"]]
    (pkg / "c.py").write_text("def f():\n    import pkg.a\n")  # a lazy import is not a module-level cycle
    assert cycles(module_graph(pkg)) == []


def _lint(tree: Path) -> subprocess.CompletedProcess:
    exe = shutil.which("lint-imports")
    if exe is None:
        pytest.fail("lint-imports is not installed: the test extra installs import-linter")
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run([exe, "--config", str(tree / "pyproject.toml")], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=120)


def _copy(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    shutil.copytree(PACKAGE, tree / "rigbench", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


def test_contracts_hold():
    res = _lint(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 broken" in res.stdout


@pytest.mark.parametrize(("module", "line", "importer", "imported"), [
    ("formats/rignet.py", "from rigbench.curation import pipeline", "rigbench.formats", "rigbench.curation"),
    ("dataset/shards.py", "from rigbench.tokenization import tokenizers", "rigbench.dataset", "rigbench.tokenization"),
    ("benchmark/metrics.py", "from rigbench.models import config", "rigbench.benchmark", "rigbench.models"),
    ("semantics/names.py", "from rigbench.commands import label", "rigbench.semantics", "rigbench.commands"),
    ("tokenization/vocab.py", "import torch", "rigbench.tokenization", "torch"),
])
def test_a_back_import_breaks_the_contracts(tmp_path, module, line, importer, imported):
    tree = _copy(tmp_path)
    target = tree / "rigbench" / module
    target.write_text(target.read_text() + f"\n{line}  # noqa\n")
    res = _lint(tree)
    assert res.returncode != 0
    assert f"{importer} is not allowed to import {imported}" in res.stdout, res.stdout
