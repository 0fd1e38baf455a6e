"""``export-inputs``: one mesh-only (or point-cloud) file per asset of a split, plus the index.

What an outside model reads, and nothing it should not: no skeleton, no
skin. ``obj`` / ``glb`` hold the mesh (vertices, triangles); ``ply`` /
``npz`` the stored surface samples with their normals (8,192 by default),
which is what point-cloud models read. Coordinates are in the normalized
frame (the stored values) or the original one (metres, canonical Y-up:
``x * scale + center``). Files are named by the asset's short name
(``inputs.short_names``) and listed in ``index.csv`` (``inputs``). Rows
are streamed shard by shard, so memory stays at one batch.
"""

from __future__ import annotations

import csv
import json
import struct
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from ...dataset.reader import split_files
from ...errors import RigbenchError
from .inputs import COLUMNS, INDEX, META, InputEntry, short_names

__all__ = ["EXPORT_FORMATS", "EXPORT_FRAMES", "ExportSummary", "export_inputs", "write_glb", "write_obj",
           "write_ply"]

EXPORT_FORMATS = ("glb", "obj", "ply", "npz")
EXPORT_FRAMES = ("normalized", "original")
_COLS = ["asset_id", "source", "category", "n_joints", "vertices", "faces", "points", "normals", "center", "scale"]


@dataclass(frozen=True)
class ExportSummary:
    """What ``export_inputs`` wrote."""

    out: Path
    count: int
    seconds: float
    index: Path


def write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Wavefront OBJ: ``v x y z`` lines (9 significant digits), then 1-based ``f a b c``."""
    with path.open("w") as f:
        np.savetxt(f, vertices, fmt="v %.9g %.9g %.9g")
        np.savetxt(f, np.asarray(faces, np.int64) + 1, fmt="f %d %d %d")


def write_glb(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Binary glTF 2.0 with one mesh: float32 POSITION and uint32 indices, no skin, no nodes but the mesh's."""
    v = np.ascontiguousarray(vertices, np.float32)
    idx = np.ascontiguousarray(faces, np.uint32).reshape(-1)
    pos, ind = v.tobytes(), idx.tobytes()
    doc = {
        "asset": {"version": "2.0", "generator": "rigbench export-inputs"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, **({"indices": 1} if len(idx) else {})}]}],
        "buffers": [{"byteLength": len(pos) + len(ind)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos), "target": 34962}]
        + ([{"buffer": 0, "byteOffset": len(pos), "byteLength": len(ind), "target": 34963}] if len(idx) else []),
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(v), "type": "VEC3",
                       "min": v.min(0).tolist(), "max": v.max(0).tolist()}]
        + ([{"bufferView": 1, "componentType": 5125, "count": len(idx), "type": "SCALAR"}] if len(idx) else []),
    }
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    binary = pos + ind
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with path.open("wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, total))
        f.write(struct.pack("<I4s", len(js), b"JSON") + js)
        f.write(struct.pack("<I4s", len(binary), b"BIN\0") + binary)


def write_ply(path: Path, points: np.ndarray, normals: np.ndarray) -> None:
    """Binary little-endian PLY of points with normals: float32 x y z nx ny nz per vertex."""
    data = np.hstack([points, normals]).astype("<f4")
    head = (f"ply\nformat binary_little_endian 1.0\ncomment rigbench export-inputs\nelement vertex {len(data)}\n"
            + "".join(f"property float {a}\n" for a in ("x", "y", "z", "nx", "ny", "nz")) + "end_header\n")
    with path.open("wb") as f:
        f.write(head.encode("ascii"))
        f.write(data.tobytes())


def _xyz(column) -> np.ndarray:
    return np.asarray(column.values.flatten().to_numpy(zero_copy_only=False), np.float64).reshape(-1, 3)


def _rows(files: list[Path], columns: list[str]) -> Iterator[dict]:
    """Each row with its list columns as numpy arrays, one record batch in memory at a time."""
    for path in files:
        for batch in pq.ParquetFile(path).iter_batches(batch_size=16, columns=columns):
            cols = {c: batch.column(c) for c in columns}
            for i in range(batch.num_rows):
                row = {c: cols[c][i] for c in columns}
                yield {
                    "asset_id": row["asset_id"].as_py(), "source": row["source"].as_py(),
                    "category": row["category"].as_py(), "n_joints": row["n_joints"].as_py(),
                    "vertices": _xyz(row["vertices"]), "points": _xyz(row["points"]),
                    "normals": _xyz(row["normals"]),
                    "faces": np.asarray(row["faces"].values.flatten().to_numpy(zero_copy_only=False),
                                        np.int64).reshape(-1, 3),
                    "center": np.asarray(row["center"].as_py(), np.float64), "scale": float(row["scale"].as_py()),
                }


def export_inputs(root: str | Path, out: str | Path, *, split: str = "test", fmt: str = "glb",
                  frame: str = "normalized", progress: Callable[[Iterable, int], Iterable] | None = None
                  ) -> ExportSummary:
    """Write one ``fmt`` file per asset of ``split`` and ``index.csv`` / ``inputs.json`` into ``out``.

    ``progress(iterable, total)`` wraps the asset loop (a progress bar).
    Raises a one-line ``RigbenchError`` for an unknown format or frame, a
    folder that is not a curated dataset or has no such split.
    """
    from ...dataset.bins import bin_labels, joint_bins
    from ...dataset.generations import dataset_fingerprint, split_fingerprint

    if fmt not in EXPORT_FORMATS:
        raise RigbenchError(f"--format must be one of {', '.join(EXPORT_FORMATS)}, got {fmt!r}")
    if frame not in EXPORT_FRAMES:
        raise RigbenchError(f"--frame must be one of {', '.join(EXPORT_FRAMES)}, got {frame!r}")
    root, out = Path(root), Path(out)
    files = split_files(root, split)
    t0 = time.perf_counter()
    head = [pq.read_table(f, columns=["asset_id", "source"]) for f in files]
    sources = [s for t in head for s in t.column("source").to_pylist()]
    names = short_names(sources)
    out.mkdir(parents=True, exist_ok=True)
    labels = bin_labels((5, 50, 150))
    rows: Iterable = _rows(files, _COLS)
    if progress is not None:
        rows = progress(rows, len(names))
    entries = []
    for name, row in zip(names, rows):
        c, s = row["center"], row["scale"]
        if frame == "original":
            v, p = row["vertices"] * s + c, row["points"] * s + c
            to_norm = (c, s)
        else:
            v, p = row["vertices"], row["points"]
            to_norm = (np.zeros(3), 1.0)
        # float32 on disk in every format (OBJ with 9 digits, exact for float32): the box below is what a peer reads
        v, p = v.astype(np.float32), p.astype(np.float32)
        file = f"{name}.{fmt}"
        if fmt == "obj":
            write_obj(out / file, v, row["faces"])
        elif fmt == "glb":
            write_glb(out / file, v, row["faces"])
        elif fmt == "ply":
            write_ply(out / file, p, row["normals"])
        else:
            np.savez(out / file, points=p, normals=row["normals"].astype(np.float32))
        geo = (v if fmt in ("obj", "glb") else p).astype(np.float64)
        if len(geo) == 0:
            geo = np.zeros((1, 3))
        bin_label = labels[int(joint_bins(np.array([row["n_joints"]]), (5, 50, 150))[0])]
        entries.append(InputEntry(name, row["asset_id"], row["source"], row["category"], bin_label,
                                  int(row["n_joints"]), frame, file, tuple(float(x) for x in to_norm[0]),
                                  float(to_norm[1]), tuple(geo.min(0).tolist()), tuple(geo.max(0).tolist())))
    with (out / INDEX).open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        writer.writerows(e.row() for e in entries)
    try:
        split_fp = split_fingerprint(root)
    except RigbenchError:
        split_fp = None
    meta = {"dataset": str(root.resolve()), "dataset_fingerprint": dataset_fingerprint(root),
            "split_fingerprint": split_fp, "split": split, "format": fmt, "frame": frame, "count": len(entries)}
    (out / META).write_text(json.dumps(meta, indent=1))
    return ExportSummary(out, len(entries), time.perf_counter() - t0, out / INDEX)
