"""What ``rigbench inspect`` shows: a JSON description and a joint tree."""

from __future__ import annotations

from ..skeleton import RiggedAsset

__all__ = ["describe", "render_tree"]


def describe(asset: RiggedAsset) -> dict:
    """One JSON-ready dict: coordinates are world-space bind pose, Y up, metres."""
    lo, hi = asset.bbox
    sk = asset.skeleton
    return {
        "format": asset.format,
        "asset_id": asset.asset_id,
        "source": asset.source,
        "n_joints": sk.n_joints,
        "joints": sk.joints.tolist(),
        "parents": sk.parents.tolist(),
        "names": list(sk.names),
        "n_vertices": len(asset.vertices),
        "n_faces": len(asset.faces),
        "n_skin_weights": 0 if asset.skin is None else len(asset.skin),
        "n_trees": asset.n_trees,
        "bbox_min": lo.tolist(),
        "bbox_max": hi.tolist(),
        "normalization": {
            "center": list(asset.normalization.center),
            "scale": asset.normalization.scale,
        },
        "warnings": list(asset.warnings),
    }


def render_tree(asset: RiggedAsset) -> None:
    """Print a summary and the joint tree with names and positions."""
    from rich.console import Console
    from rich.markup import escape
    from rich.tree import Tree

    sk = asset.skeleton
    lo, hi = asset.bbox
    console = Console()
    console.print(f"[bold]{escape(asset.source)}[/bold]  ({asset.format}, id {asset.asset_id[:12]})")
    console.print(
        f"{sk.n_joints} joints, {len(asset.vertices)} vertices, {len(asset.faces)} faces, "
        f"{0 if asset.skin is None else len(asset.skin)} skin weights"
    )
    console.print(
        "bbox (m, Y up): "
        + " .. ".join("[" + ", ".join(f"{c:.4g}" for c in v) + "]" for v in (lo, hi))
    )
    for line in asset.warnings:
        console.print(f"[yellow]warning:[/yellow] {escape(line)}")
    nodes = []
    for k, (name, p) in enumerate(zip(sk.names, sk.parents.tolist())):
        x, y, z = sk.joints[k]
        label = f"{escape(name)} [dim]({x:.4g}, {y:.4g}, {z:.4g})[/dim]"
        nodes.append(Tree(label) if p < 0 else nodes[p].add(label))
    console.print(nodes[0])
