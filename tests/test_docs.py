"""The documentation in ``docs/`` stays true to the code and self-contained.

- no page (nor the README) points outside the repository;
- every column of every Arrow schema in ``rigbench.schema`` is documented in
  ``docs/dataset.md``;
- every status and reason code curation can write is documented in
  ``docs/filters.md`` (and every scoring failure reason in ``docs/metrics.md``);
- every relative link between the pages resolves, anchors included.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pyarrow as pa
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))
EXPECTED_PAGES = {"index", "architecture", "record", "dataset", "filters", "split", "tokenization", "metrics"}


def _text(name: str) -> str:
    return (DOCS / name).read_text(encoding="utf-8")


def _documented(code: str, text: str) -> bool:
    """``code`` appears as inline code (``code``) in ``text``."""
    return f"`{code}`" in text


def test_every_page_exists():
    assert EXPECTED_PAGES <= {p.stem for p in PAGES}


def test_index_links_every_page():
    linked = {t.partition("#")[0] for t in relative_links(_text("index.md"))}
    missing = sorted(p.name for p in PAGES if p.name != "index.md" and p.name not in linked)
    assert not missing, f"docs/index.md does not link: {missing}"


# --------------------------------------------------------------- (a) no outside paths
# An absolute path: a "/" that starts a token (line start, whitespace, quote,
# backtick, bracket, "=" or ","), followed by a name. URLs do not match (their
# slashes follow ":" or "/"), nor do relative paths ("docs/x.md"), divisions
# ("x / scale") or "~/.cache/rigbench", which is the user's cache, not a
# path of this machine.
_ABSOLUTE = re.compile(r"(?:^|(?<=[\s`'\"(\[=,]))/[A-Za-z_][\w.\-]*", re.MULTILINE)
_OUTSIDE = ("../", "..\\", "shared/")
_PRIVATE_DOCS = ("DESIGN.md", "PEERS.md", "STYLE.md")


def outside_references(text: str) -> list[str]:
    """Every mention in ``text`` of a path outside the repository (or of the private design notes)."""
    found = [s for s in _OUTSIDE if s in text]
    found += [m.group(0) for m in _ABSOLUTE.finditer(text)]
    lower = text.lower()
    found += [name for name in _PRIVATE_DOCS if name.lower() in lower]
    return found


def test_outside_reference_detector():
    assert outside_references("see ../shared/DESIGN.md") == ["../", "shared/", "DESIGN.md"]
    assert outside_references("open `/tmp/x/ds` or /work/main") == ["/tmp", "/work"]
    assert outside_references('path="/home/me"') == ["/home"]
    clean = ("docs/record.md, `rigbench/curation/work.py`, x / scale, https://example.org/a/b, "
             "train/val/test, ~/.cache/rigbench, `/`, 1/2")
    assert outside_references(clean) == []


@pytest.mark.parametrize("path", [*PAGES, ROOT / "README.md"], ids=lambda p: p.name)
def test_no_path_outside_the_repository(path: Path):
    assert outside_references(path.read_text(encoding="utf-8")) == []


# --------------------------------------------------------------- (b) every column documented
def _schemas() -> dict[str, pa.Schema]:
    import rigbench.schema as schema

    return {name: value for name, value in vars(schema).items()
            if isinstance(value, pa.Schema) and not name.startswith("_")}


def test_schemas_found():
    names = set(_schemas())
    assert {"SHARD_SCHEMA", "SPLIT_SCHEMA", "ASSIGNMENT_SCHEMA", "MANIFEST_SCHEMA", "TOKEN_SCHEMA",
            "RESULTS_SCHEMA", "SYNTH_MANIFEST_SCHEMA"} <= names


@pytest.mark.parametrize("name", sorted(_schemas()))
def test_every_schema_column_is_documented(name: str):
    text = _text("dataset.md")
    assert _documented(name, text), f"{name} is not documented in docs/dataset.md"
    missing = [f.name for f in _schemas()[name] if not _documented(f.name, text)]
    assert not missing, f"{name} columns missing from docs/dataset.md: {missing}"


def test_per_tau_result_columns_are_documented():
    from rigbench.benchmark.scoring import PER_TAU

    text = _text("dataset.md")
    assert _documented("{metric}@{tau}", text)
    missing = [m for m in PER_TAU if f"`{m}@" not in text]
    assert not missing, f"per-tau result columns missing from docs/dataset.md: {missing}"


# --------------------------------------------------------------- (c) every reason code documented
CURATION = ROOT / "rigbench" / "curation"
# Functions whose return values are reason codes: discovery's kind of a
# skipped file, and the executors' verdict on a dead worker.
_RETURNING_REASONS = {"_kind_by_ext", "_death"}


def _string(node: ast.AST | None) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _callee(node: ast.Call) -> str:
    f = node.func
    return f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""


def _keyword(node: ast.Call, name: str) -> str | None:
    return next((_string(k.value) for k in node.keywords if k.arg == name), None)


def reason_literals(tree: ast.AST) -> set[str]:
    """Reason codes written as literals at the places a reason is given in curation code.

    ``failure(task, "code", ...)``, ``Skipped(path, status, "code", ...)``,
    ``FileResult(path, id, status, "code", ...)`` (or ``reason="code"``),
    ``{"reason": "code"}``, ``reason, detail = "code", ...`` and
    ``x.status, x.reason = ..., "code"``, and the returns of the functions
    in ``_RETURNING_REASONS``.
    """
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            position = {"failure": 1, "Skipped": 2, "FileResult": 3}.get(_callee(node))
            if position is not None:
                if len(node.args) > position:
                    found.add(_string(node.args[position]))
                found.add(_keyword(node, "reason"))
        elif isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if _string(key) == "reason":
                    found.add(_string(value))
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                targets = target.elts if isinstance(target, ast.Tuple) else [target]
                values = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
                for t, v in zip(targets, values):
                    named = t.id if isinstance(t, ast.Name) else t.attr if isinstance(t, ast.Attribute) else ""
                    if named == "reason" and len(targets) == len(values):
                        found.add(_string(v))
        elif isinstance(node, ast.FunctionDef) and node.name in _RETURNING_REASONS:
            for ret in ast.walk(node):
                if isinstance(ret, ast.Return) and ret.value is not None:
                    value = ret.value.elts[0] if isinstance(ret.value, ast.Tuple) and ret.value.elts else ret.value
                    found.add(_string(value))
    found.discard(None)
    return found


def curation_reason_codes() -> set[str]:
    """Every status and reason code a curation manifest can carry."""
    from rigbench import errors
    from rigbench.curation import discover
    from rigbench.curation.filters import REJECT_CODES, REPORT_CODES
    from rigbench.schema import STATUSES

    codes = set(REJECT_CODES) | set(REPORT_CODES) | set(STATUSES) | set(discover._KINDS)
    # Load errors are recorded under their class's code (work.process_file).
    codes |= {cls.code for cls in vars(errors).values()
              if isinstance(cls, type) and issubclass(cls, errors.RigbenchError)}
    for path in sorted(CURATION.rglob("*.py")):
        codes |= reason_literals(ast.parse(path.read_text(encoding="utf-8")))
    return codes


def test_reason_collector_finds_every_kind_of_site():
    codes = curation_reason_codes()
    # One of each way a reason is written: a filter, a report, a load error, a
    # discovery kind, a skipped entry, a dict record, a tuple assignment, a
    # returned kind, a worker failure, an attribute assignment.
    expected = {"terminal_outside_mesh", "unused_joints", "corrupt_file", "texture", "companion",
                "exact_duplicate", "broken_symlink", "unknown_type", "loader_crash", "timeout",
                "out_of_memory", "internal_error", "multiple_skeletons", "no_skeleton", "degenerate_mesh",
                "accepted", "not_an_asset"}
    assert expected <= codes, expected - codes
    sample = ast.parse('failure(t, "a_code", "x")\nSkipped(r, "failed", "b_code", "d")\n'
                       'reason, detail = "c_code", "why"\nr.status, r.reason = "rejected", "d_code"\n'
                       '{"path": p, "reason": "e_code"}\nFileResult(p, c, "rejected", "f_code", "x")\n')
    assert reason_literals(sample) == {"a_code", "b_code", "c_code", "d_code", "e_code", "f_code"}


def test_every_reason_code_is_documented():
    text = _text("filters.md")
    missing = sorted(c for c in curation_reason_codes() if not _documented(c, text))
    assert not missing, f"reason codes missing from docs/filters.md: {missing}"


def test_every_scoring_failure_reason_is_documented():
    from rigbench.benchmark.hub.predictions import FAILURE_REASONS

    text = _text("metrics.md")
    missing = sorted(c for c in FAILURE_REASONS if not _documented(c, text))
    assert not missing, f"failure reasons missing from docs/metrics.md: {missing}"


def test_every_tokenization_scheme_is_documented():
    from rigbench.tokenization import SCHEMES

    text = _text("tokenization.md")
    missing = sorted(s for s in SCHEMES if not _documented(s, text))
    assert not missing, f"schemes missing from docs/tokenization.md: {missing}"


# --------------------------------------------------------------- (d) links resolve
_LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
_FENCE = re.compile(r"^(```|~~~)")


def _prose(text: str) -> str:
    """``text`` without fenced code blocks (links and headings there are not Markdown)."""
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            out.append(line)
    return "\n".join(out)


def anchors(text: str) -> set[str]:
    """GitHub's heading anchors: lowercase, punctuation dropped, spaces to hyphens, repeats numbered."""
    seen: dict[str, int] = {}
    out = set()
    for line in _prose(text).splitlines():
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def test_anchor_slugs():
    text = "# Title\n## `index.json`\n### `SHARD_SCHEMA`\n## `rignet` (default)\n## A, b\n## A, b\n```\n# not\n```\n"
    assert anchors(text) == {"title", "indexjson", "shard_schema", "rignet-default", "a-b", "a-b-1"}


def relative_links(text: str) -> list[str]:
    """Link targets in ``text`` that are not URLs (``#anchor``, ``page.md``, ``page.md#anchor``)."""
    return [t for t in _LINK.findall(_prose(text)) if not re.match(r"^[a-z][a-z0-9+.\-]*:", t)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_resolve(page: Path):
    broken = []
    for target in relative_links(page.read_text(encoding="utf-8")):
        file_part, _, anchor = target.partition("#")
        dest = (page.parent / file_part).resolve() if file_part else page
        if not dest.is_file() or ROOT not in dest.parents:
            broken.append(f"{target} (no such file in the repository)")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest.read_text(encoding="utf-8")):
            broken.append(f"{target} (no heading #{anchor} in {dest.name})")
    assert not broken, f"{page.name}: broken links: {broken}"
