"""The rule labels of every corpus asset, dumped, and two dumps diffed (before/after a labeler change).

    python bench/label_diff.py dump CORPUS OUT.json       # with the rigbench on PYTHONPATH
    python bench/label_diff.py diff BEFORE.json AFTER.json [--md OUT.md]

``dump`` labels every file the loaders read (the file's own category, else the
inferred one; VRM maps used where the labeler takes them) and writes per asset
the category, joint names and classes; files that fail to load are listed with
their reason. ``diff`` prints, per asset, each joint whose class (or the
asset's category) changed, with the signal that decided the new class when
the after-dump has it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def dump(corpus: Path, out: Path) -> None:
    from rigbench.formats.reading import load
    from rigbench.semantics.categories import infer_category
    from rigbench.semantics.labels import RuleLabeler

    try:
        from rigbench.semantics.labels import label_asset
    except ImportError:  # a labeler without file maps or signals
        label_asset = None
    exts = {".fbx", ".glb", ".gltf", ".vrm", ".usda", ".usdz", ".usdc", ".usd", ".pmx", ".blend", ".dae", ".obj"}
    res: dict[str, dict] = {}
    for p in sorted(corpus.rglob("*")):
        if p.suffix.lower() not in exts or not p.is_file():
            continue
        rel = str(p.relative_to(corpus))
        try:
            assets = load(p)
        except Exception as err:  # every failure is recorded, the dump goes on
            res[rel] = {"error": f"{type(err).__name__}: {err}".splitlines()[0][:200]}
            continue
        for i, a in enumerate(assets):
            sk = a.skeleton
            key = rel if len(assets) == 1 else f"{rel}#{i}"
            if label_asset is not None:
                e = label_asset(a)
                res[key] = {"category": e.category, "names": list(sk.names), "classes": list(e.classes),
                            "signals": list(e.signals), "details": list(e.details)}
            else:
                cat = a.category or infer_category(sk)[0]
                res[key] = {"category": cat, "names": list(sk.names),
                            "classes": list(RuleLabeler().label(sk, cat)[0])}
    out.write_text(json.dumps(res, indent=0, ensure_ascii=False))
    print(f"{len(res)} assets ({sum('error' in v for v in res.values())} failed to load) -> {out}")


def diff(before: Path, after: Path, md: Path | None) -> None:
    a, b = json.loads(before.read_text()), json.loads(after.read_text())
    lines, n_changed, n_joints = [], 0, 0
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key, {}), b.get(key, {})
        if "error" in x or "error" in y or not x or not y:
            if ("error" in x) != ("error" in y) or not x or not y:
                lines.append(f"- `{key}`: loads {'now' if 'error' in x else 'no longer'}")
            continue
        n_joints += len(y["classes"])
        head = f"- `{key}`" + (f" (category {x['category']} -> {y['category']})" if x["category"] != y["category"]
                               else f" ({y['category']})")
        changed = [(i, n, c, d) for i, (n, c, d) in enumerate(zip(y["names"], x["classes"], y["classes"])) if c != d]
        if not changed and x["category"] == y["category"]:
            continue
        n_changed += len(changed)
        items = []
        for i, n, c, d in changed:
            why = ""
            if "signals" in y:
                why = y["signals"][i] + (f": {y['details'][i]}" if y["details"][i] else "")
            items.append(f"`{n}` {c} -> {d}" + (f" ({why})" if why else ""))
        lines.append(head + ": " + "; ".join(items))
    text = "\n".join([f"{n_changed} of {n_joints} joints changed class", *lines])
    print(text)
    if md:
        md.write_text(text + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("dump")
    d.add_argument("corpus", type=Path)
    d.add_argument("out", type=Path)
    f = sub.add_parser("diff")
    f.add_argument("before", type=Path)
    f.add_argument("after", type=Path)
    f.add_argument("--md", type=Path, default=None)
    args = ap.parse_args()
    if args.cmd == "dump":
        dump(args.corpus, args.out)
    else:
        diff(args.before, args.after, args.md)


if __name__ == "__main__":
    main()
