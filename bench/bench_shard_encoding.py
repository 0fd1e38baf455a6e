"""Shard encoding cost: CPU ms and KB per row of the Parquet write, by column layout and codec.

Usage: python bench/bench_shard_encoding.py [--corpus DIR] [--rounds 3]

Curates the accepted corpus Quaternius FBX/GLB rows in this process (as
``bench/bench_curate.py``'s stages section does), builds their shard
table (``dataset.rows.rows_table``) and writes it to memory with the shard
writer options (``dataset.shards.SHARD_WRITER_OPTIONS``), then with one
change at a time:

- codec: uncompressed, lz4 (the level of zstd is ``compression_level``);
- float16 points and normals (what peers store for model input);
- "flat" xyz columns: ``list<float32>`` of 3 V values instead of
  ``list<fixed_size_list<float32, 3>>`` (Parquet writes a repetition and a
  definition level for every coordinate of a nested list; a flat list has
  one list level);
- flat and float16 together.

Only the first row is the format rigbench writes; the others are what a
schema change would buy. Figures are CPU time of this process, best of
``--rounds``; the per-column split of the current format follows.
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
XYZ = ("joints", "vertices", "faces", "points", "normals")


def corpus_rows(corpus: Path) -> list[dict]:
    """Shard row dicts of the accepted corpus FBX/GLB assets, sorted by asset id."""
    sys.path.insert(0, str(ROOT / "bench"))
    from bench_curate import _fbx_glb_raw

    from rigbench.curation.discover import discover
    from rigbench.curation.pipeline import _hash_input
    from rigbench.curation.work import FileTask, WorkConfig, _curate_asset, _load, warm_up

    cfg = WorkConfig()
    warm_up(cfg)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_enc_") as tmp:
        for item in discover(_fbx_glb_raw(corpus, Path(tmp))).inputs:
            task = FileTask(item.path, item.abspath, item.format, _hash_input(item), item.by_content, item.note)
            try:
                result = _curate_asset(task, cfg, _load(task, cfg)[0], 0.0)
            except Exception:
                continue
            if result.row is not None:
                rows.append({**result.row, "source": result.path, "group_id": "g-0", "category": result.category})
    return sorted(rows, key=lambda r: r["asset_id"])


def relayout(table: pa.Table, flat: bool, half: bool) -> pa.Table:
    """``table`` with the xyz columns flattened and/or points and normals as float16."""
    for name in XYZ:
        if not flat and not (half and name in ("points", "normals")):
            continue
        col = table.column(name).combine_chunks()
        values = col.values.values
        if half and name in ("points", "normals"):
            values = pa.array(values.to_numpy().astype(np.float16), pa.float16())
        if flat:
            offsets = pa.array(col.offsets.to_numpy() * 3, pa.int32())
            new = pa.ListArray.from_arrays(offsets, values)
        else:
            new = pa.ListArray.from_arrays(col.offsets, pa.FixedSizeListArray.from_arrays(values, 3))
        table = table.set_column(table.schema.get_field_index(name), name, new)
    return table


def encode(table: pa.Table, **change) -> int:
    """Bytes of ``table`` written with the shard writer options plus ``change``."""
    from rigbench.dataset.shards import ROW_GROUP_ROWS, SHARD_DICTIONARY_COLUMNS, SHARD_WRITER_OPTIONS

    opts = {**SHARD_WRITER_OPTIONS, **change}
    if "points" not in table.schema.names:
        opts["use_byte_stream_split"] = False
    elif opts.get("use_byte_stream_split"):  # the points leaf under either layout
        flat = not pa.types.is_fixed_size_list(table.schema.field("points").type.value_type)
        opts["use_byte_stream_split"] = ["points.list.item" if flat else "points.list.item.list.item"]
    buf = io.BytesIO()
    with pq.ParquetWriter(buf, table.schema, use_dictionary=[c for c in SHARD_DICTIONARY_COLUMNS
                                                             if c in table.schema.names], **opts) as w:
        w.write_table(table, row_group_size=ROW_GROUP_ROWS)
    return buf.tell()


def best(fn, rounds: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(rounds):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared" / "corpus"))
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    from rigbench.dataset.rows import rows_table

    rows = corpus_rows(Path(args.corpus))
    n = len(rows)
    t_build, table = best(lambda: rows_table(rows), args.rounds)
    print(f"{n} accepted corpus FBX/GLB rows, {table.nbytes / n / 1e3:.0f} KB a row in Arrow; "
          f"rows_table {1e3 * t_build / n:.2f} ms a row")
    none = {"compression": "none", "compression_level": None}
    cases = [("shard format (zstd 1)", table, {}), ("uncompressed", table, none),
             ("lz4", table, {"compression": "lz4", "compression_level": None}),
             ("float16 points/normals", relayout(table, False, True), {}),
             ("flat xyz", relayout(table, True, False), {}),
             ("flat xyz, uncompressed", relayout(table, True, False), none),
             ("flat xyz + float16", relayout(table, True, True), {})]
    print(f"{'layout / codec':>28} {'ms/row':>7} {'KB/row':>7}")
    for label, tab, change in cases:
        t, size = best(lambda tab=tab, change=change: encode(tab, **change), args.rounds)
        print(f"{label:>28} {1e3 * t / n:7.2f} {size / n / 1e3:7.1f}")
    print("per column, shard format (ms/row zstd 1 | uncompressed, KB/row):")
    for name in ("points", "normals", "vertices", "faces", "skin_vertex", "skin_weight"):
        sub = table.select([name])
        t, size = best(lambda sub=sub: encode(sub), args.rounds)
        tu, _ = best(lambda sub=sub: encode(sub, **none), args.rounds)
        print(f"{name:>28} {1e3 * t / n:7.2f} | {1e3 * tu / n:5.2f} {size / n / 1e3:7.1f}")


if __name__ == "__main__":
    main()
