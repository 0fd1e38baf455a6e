"""``rigbench score PREDS [--gt OUT]`` and ``rigbench compare A.parquet B.parquet``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["register", "summary_path"]


def summary_path(results: Path) -> Path:
    """The summary JSON written beside a results Parquet: ``results.summary.json``."""
    return results.with_name(results.stem + ".summary.json")


def _taus(values: list[str]) -> list[float]:
    from ..errors import RigbenchError

    out = []
    for v in values:
        for part in v.split(","):
            try:
                out.append(float(part))
            except ValueError as err:
                raise RigbenchError(f"--tau: not a number: {part!r}") from err
    return out


def _default_gt() -> Path:
    from ..errors import RigbenchError

    cwd = Path.cwd()
    if not (cwd / "index.json").is_file():
        raise RigbenchError(f"--gt not given and {cwd} is not a curated dataset (no index.json); pass --gt OUT")
    return cwd


def _fmt(v: float | None, chamfer: bool) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.3f}" if chamfer else f"{v:.4f}"


def _print_summary(summary: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    pre = summary.get("peer_preprocess", "none")
    title = f"{summary['method']} on {summary['split']} ({summary['protocol']} protocol"
    title += f", {pre} preprocessing)" if pre != "none" else ")"
    table = Table(title=title)
    for head in ("metric", "mean (failures = 0)", "95% CI", "valid-only mean"):
        table.add_column(head, justify="right" if head != "metric" else "left")
    for name, m in summary["metrics"].items():
        ch = name.startswith("cd_")
        label = f"{name} (x1e-2)" if ch else name
        ci = f"[{_fmt(m['ci'][0], ch)}, {_fmt(m['ci'][1], ch)}]"
        table.add_row(label, _fmt(m["mean"], ch), ci, _fmt(m["valid_mean"], ch))
    Console().print(table)


def _inputs_for(preds: Path, inputs: Path | None):
    """The export-inputs index: ``--inputs``, else ``index.csv`` beside the predictions, else None."""
    from ..benchmark.hub.inputs import INDEX, read_inputs

    if inputs is not None:
        return read_inputs(inputs)
    folder = preds if preds.is_dir() else preds.parent
    return read_inputs(folder) if (folder / INDEX).is_file() else None


def _sources(root: Path, gt) -> list[tuple[str, str]]:
    """(source, asset id) of every accepted asset: the manifest's, else every split's rows."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..dataset.reader import open_dataset, split_files
    from ..errors import RigbenchError

    unreadable = (RigbenchError, OSError, KeyError, pa.ArrowException)

    pairs: list[tuple[str, str]] = []
    try:
        m = open_dataset(root).manifest()
        status = m.column("status").to_pylist() if m.num_rows else []
        pairs = [(p, a) for p, a, s in zip(m.column("path").to_pylist(), m.column("asset_id").to_pylist(),
                                           status) if s == "accepted" and a]
    except unreadable:  # a dataset without a readable manifest still has its split rows
        pairs = []
    if not pairs:
        for split in ("train", "val", "test"):
            try:
                files = split_files(root, split)
            except unreadable:  # a split may be absent (no val)
                continue
            for f in files:
                t = pq.read_table(f, columns=["source", "asset_id"])
                pairs += list(zip(t.column("source").to_pylist(), t.column("asset_id").to_pylist()))
    have = {a for _, a in pairs}
    return pairs + [(s, a) for s, a in zip(gt.source, gt.asset_ids) if a not in have]


def _report(table, summary: dict, meta, split: str, out: Path) -> None:
    c, files = summary["counts"], meta.files
    reasons = ", ".join(f"{k} {v}" for k, v in c["failures"].items())
    first = next(k for k in summary["metrics"] if k.startswith("f1@"))
    typer.echo(
        f"files: {files.get('scored', 0)} scored, {files.get('failed', 0)} failed, "
        f"{files.get('unmatched', 0)} unmatched, {files.get('ignored', 0)} ignored"
    )
    for f, why in meta.unmatched[:8]:
        typer.echo(f"  unmatched {f}: {why}")
    if len(meta.unmatched) > 8:
        typer.echo(f"  ... {len(meta.unmatched) - 8} more unmatched (listed in {summary_path(out)})")
    names, fails, details = (table.column(k).to_pylist() for k in ("name", "failure", "detail"))
    shown = [(n, f, d) for n, f, d in zip(names, fails, details) if f and f != "missing_prediction"]
    for n, f, d in shown[:8]:
        typer.echo(f"  failed {n}: {f}{f' ({d})' if d else ''}")
    if meta.misfit:
        hint = f"; they fit --frame {meta.likely_frame}" if meta.likely_frame else ""
        typer.echo(f"warning: {meta.misfit} predictions do not fit the {meta.frame!r} frame{hint}", err=True)
    forests = summary.get("forest_share")
    extra = f"; {100 * forests:.0f}% of valid predictions are forests" if forests else ""
    typer.echo(
        f"scored {c['assets']} '{split}' assets: {c['valid']} valid, {c['failed']} failed"
        f"{f' ({reasons})' if reasons else ''}{extra}; {first} = {summary['metrics'][first]['mean']:.4f}; "
        f"wrote {out} and {summary_path(out)}"
    )


def score(
    preds: Annotated[Path, typer.Argument(help="Predictions: a folder of per-asset files (named by asset id, "
                                          "export-inputs short name or source stem) or one .parquet")],
    gt: Annotated[Path | None, typer.Option(help="Curated dataset (default: the current directory)")] = None,
    split: Annotated[str, typer.Option(help="Ground-truth split to score against")] = "test",
    tau: Annotated[list[str] | None, typer.Option(help="Distance threshold(s), repeatable or comma list "
                                                  "(default: 0.01)")] = None,
    protocol: Annotated[str, typer.Option(help="Bone distances: rignet (sampled, RigNet/MagicArticulate/"
                                          "Puppeteer), unirig (UniRig's evaluation) or exact")] = "rignet",
    frame: Annotated[str, typer.Option(help="Frame of the predictions: normalized, original (metres), input "
                                       "(the exported inputs'), or a peer's: rignet, unirig, magicarticulate, "
                                       "puppeteer")] = "normalized",
    peer_preprocess: Annotated[str, typer.Option(help="none, or magicarticulate: their evaluate.py merge "
                                                 "(0.0025) and connectivity (0.02) steps on both sides")] = "none",
    inputs: Annotated[Path | None, typer.Option(help="export-inputs folder (default: index.csv beside PREDS)")] = None,
    out: Annotated[Path, typer.Option(help="Per-asset results Parquet; the summary JSON goes beside it")] = Path(
        "results.parquet"
    ),
    name: Annotated[str | None, typer.Option(help="Method name in reports (default: the PREDS name)")] = None,
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples for the 95% CIs")] = 1000,
    seed: Annotated[int, typer.Option(help="Bootstrap seed")] = 0,
) -> None:
    """Score predicted skeletons against a split with the pinned protocol.

    Every file in PREDS is scored, failed (with its reason), unmatched (its
    name names no asset of the split, or several) or ignored (not a prediction
    kind). Missing or invalid predictions are failures: counted with their
    reason and scored as an empty prediction in the headline means.

    Example: rigbench score preds/ --gt out/ --frame input --tau 0.01,0.02 --out results.parquet
    """
    from rich.progress import track

    from ..benchmark.aggregate import summarize
    from ..benchmark.hub.naming import make_resolver
    from ..benchmark.hub.predictions import read_predictions
    from ..benchmark.scoring import read_ground_truth, results_meta, score_predictions, write_results
    from ..errors import RigbenchError

    if bootstrap < 0:
        raise RigbenchError(f"--bootstrap must be >= 0, got {bootstrap}")
    root = gt if gt is not None else _default_gt()
    ground = read_ground_truth(root, split)
    index = _inputs_for(preds, inputs)
    resolve = make_resolver(split, ground.asset_ids, _sources(root, ground), index)
    predictions = read_predictions(preds, resolve)
    table = score_predictions(
        ground,
        predictions,
        taus=_taus(tau) if tau else [0.01],
        protocol=protocol,
        frame=frame,
        peer_preprocess=peer_preprocess,
        inputs=index,
        method=name or preds.stem,
        predictions=str(preds),
        progress=lambda it: track(it, description="scoring", transient=True),
    )
    write_results(table, out)
    meta = results_meta(table)
    summary = summarize(table, meta, n_boot=bootstrap, seed=seed)
    summary_path(out).write_text(json.dumps(summary, indent=1))
    _print_summary(summary)
    _report(table, summary, meta, split, out)


def compare(
    a: Annotated[Path, typer.Argument(help="Results Parquet of method A")],
    b: Annotated[Path, typer.Argument(help="Results Parquet of method B")],
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples")] = 1000,
    seed: Annotated[int, typer.Option(help="Bootstrap seed")] = 0,
    out: Annotated[Path | None, typer.Option(help="Also write the comparison as JSON")] = None,
    force: Annotated[bool, typer.Option(help="Pair results from different datasets, splits or protocols")] = False,
) -> None:
    """Paired bootstrap of B - A per metric on the assets both scored.

    A method is called better only when the paired 95% CI excludes zero; p and
    the CI come from the same resamples. Results from different datasets,
    splits, protocols or preprocessing are refused (--force pairs them).

    Example: rigbench compare retrieval.parquet mymodel.parquet
    """
    from rich.console import Console
    from rich.table import Table

    from ..benchmark.aggregate import compare_results
    from ..benchmark.scoring import read_results
    from ..errors import RigbenchError

    if bootstrap < 1:
        raise RigbenchError(f"--bootstrap must be >= 1, got {bootstrap}")
    r = compare_results(read_results(a), read_results(b), n_boot=bootstrap, seed=seed, force=force,
                        labels=(str(a), str(b)))
    table = Table(title=f"B - A: {r['b']} - {r['a']} on {r['n']} assets")
    for head in ("metric", "A", "B", "B - A", "95% CI", "p", "better"):
        table.add_column(head, justify="left" if head == "metric" else "right")
    for name, m in r["metrics"].items():
        ch = name.startswith("cd_")
        table.add_row(
            f"{name} (x1e-2)" if ch else name,
            _fmt(m["mean_a"], ch),
            _fmt(m["mean_b"], ch),
            _fmt(m["diff"], ch),
            f"[{_fmt(m['ci'][0], ch)}, {_fmt(m['ci'][1], ch)}]",
            f"{m['p']:.4f}",
            {"a": r["a"], "b": r["b"], "tie": "-"}[m["better"]],
        )
    Console().print(table)
    if out is not None:
        out.write_text(json.dumps(r, indent=1))
    first = next(k for k in r["metrics"] if k.startswith("f1@"))
    m = r["metrics"][first]
    for line in r["forced"]:
        typer.echo(f"warning: forced: {line}", err=True)
    typer.echo(
        f"compared {r['n']} common assets ({r['only_a']} only in A, {r['only_b']} only in B); "
        f"{first}: B - A = {m['diff']:+.4f}, p = {m['p']:.4f}"
    )


def register(app: typer.Typer) -> None:
    app.command()(score)
    app.command()(compare)
