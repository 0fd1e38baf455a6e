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

    table = Table(title=f"{summary['method']} on {summary['split']} ({summary['protocol']} protocol)")
    for head in ("metric", "mean (failures = 0)", "95% CI", "valid-only mean"):
        table.add_column(head, justify="right" if head != "metric" else "left")
    for name, m in summary["metrics"].items():
        ch = name.startswith("cd_")
        label = f"{name} (x1e-2)" if ch else name
        ci = f"[{_fmt(m['ci'][0], ch)}, {_fmt(m['ci'][1], ch)}]"
        table.add_row(label, _fmt(m["mean"], ch), ci, _fmt(m["valid_mean"], ch))
    Console().print(table)


def score(
    preds: Annotated[Path, typer.Argument(help="Predictions: a folder of <asset_id>.json / _rig.txt / rigged files, "
                                          "or one .parquet (asset_id, joints, parents)")],
    gt: Annotated[Path | None, typer.Option(help="Curated dataset (default: the current directory)")] = None,
    split: Annotated[str, typer.Option(help="Ground-truth split to score against")] = "test",
    tau: Annotated[list[str] | None, typer.Option(help="Distance threshold(s), repeatable or comma list")] = None,
    protocol: Annotated[str, typer.Option(help="Bone distances: rignet (sampled, peer-compatible) or exact")] = (
        "rignet"
    ),
    frame: Annotated[str, typer.Option(help="Frame of the predictions: normalized or original (metres)")] = (
        "normalized"
    ),
    out: Annotated[Path, typer.Option(help="Per-asset results Parquet; the summary JSON goes beside it")] = Path(
        "results.parquet"
    ),
    name: Annotated[str | None, typer.Option(help="Method name in reports (default: the PREDS name)")] = None,
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples for the 95% CIs")] = 1000,
    seed: Annotated[int, typer.Option(help="Bootstrap seed")] = 0,
) -> None:
    """Score predicted skeletons against a split with the pinned protocol.

    Missing or invalid predictions are failures: counted with their reason and
    scored as an empty prediction in the headline means.

    Example: rigbench score preds/ --gt out/ --tau 0.01,0.02 --out results.parquet
    """
    from rich.progress import track

    from ..benchmark.aggregate import summarize
    from ..benchmark.predictions import read_predictions
    from ..benchmark.scoring import read_ground_truth, results_meta, score_predictions, write_results
    from ..errors import RigbenchError

    if bootstrap < 0:
        raise RigbenchError(f"--bootstrap must be >= 0, got {bootstrap}")
    ground = read_ground_truth(gt if gt is not None else _default_gt(), split)
    predictions = read_predictions(preds)
    table = score_predictions(
        ground,
        predictions,
        taus=_taus(tau) if tau else [0.01],
        protocol=protocol,
        frame=frame,
        method=name or preds.stem,
        predictions=str(preds),
        progress=lambda it: track(it, description="scoring", transient=True),
    )
    write_results(table, out)
    summary = summarize(table, results_meta(table), n_boot=bootstrap, seed=seed)
    summary_path(out).write_text(json.dumps(summary, indent=1))
    _print_summary(summary)
    c = summary["counts"]
    reasons = ", ".join(f"{k} {v}" for k, v in c["failures"].items())
    unknown = summary["unknown_ids"]
    extra = f"; {len(unknown)} predictions for ids not in '{split}': {', '.join(unknown[:5])}" if unknown else ""
    extra += "..." if len(unknown) > 5 else ""
    first = next(k for k in summary["metrics"] if k.startswith("f1@"))
    typer.echo(
        f"scored {c['assets']} assets: {c['valid']} valid, {c['failed']} failed"
        f"{f' ({reasons})' if reasons else ''}{extra}; {first} = {summary['metrics'][first]['mean']:.4f}; "
        f"wrote {out} and {summary_path(out)}"
    )


def compare(
    a: Annotated[Path, typer.Argument(help="Results Parquet of method A")],
    b: Annotated[Path, typer.Argument(help="Results Parquet of method B")],
    bootstrap: Annotated[int, typer.Option(help="Bootstrap resamples")] = 1000,
    seed: Annotated[int, typer.Option(help="Bootstrap seed")] = 0,
    out: Annotated[Path | None, typer.Option(help="Also write the comparison as JSON")] = None,
) -> None:
    """Paired bootstrap of B - A per metric on the assets both scored.

    Example: rigbench compare retrieval.parquet mymodel.parquet
    """
    from rich.console import Console
    from rich.table import Table

    from ..benchmark.aggregate import compare_results
    from ..benchmark.scoring import read_results
    from ..errors import RigbenchError

    if bootstrap < 1:
        raise RigbenchError(f"--bootstrap must be >= 1, got {bootstrap}")
    r = compare_results(read_results(a), read_results(b), n_boot=bootstrap, seed=seed)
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
    typer.echo(
        f"compared {r['n']} common assets ({r['only_a']} only in A, {r['only_b']} only in B); "
        f"{first}: B - A = {m['diff']:+.4f}, p = {m['p']:.4f}"
    )


def register(app: typer.Typer) -> None:
    app.command()(score)
    app.command()(compare)
