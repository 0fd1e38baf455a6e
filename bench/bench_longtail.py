"""Long-tail readers on large files: MB/s of PMX and COLLADA models written here, against the corpus FBX loader.

Usage: python bench/bench_longtail.py [CORPUS_DIR] [--vertices N] [--repeat R]

The corpus's PMX and COLLADA samples are a few kilobytes, so their MB/s in
bench_ingest.py measures per-file overhead. This script writes one PMX
(N vertices, mixed BDEF1/BDEF2/BDEF4/SDEF weights, 100 bones) and one
COLLADA file (N vertices, 4 weights each, 60 joints) into a temporary
folder, loads each R times and prints the best time and MB/s next to the
FBX loader's MB/s over the corpus's FBX files (target: within 2x).
"""

from __future__ import annotations

import argparse
import struct
import tempfile
from pathlib import Path

import numpy as np
from bench_ingest import load_times  # bench/ is the script's folder, first on sys.path

import rigbench


def _text(s: str) -> bytes:
    raw = s.encode("utf-16-le")
    return struct.pack("<i", len(raw)) + raw


def write_pmx(path: Path, n: int, n_bones: int = 100) -> None:
    rng = np.random.default_rng(0)
    out = [b"PMX " + struct.pack("<fB", 2.0, 8) + bytes([0, 0, 4, 1, 1, 2, 1, 1]) + _text("m") * 2 + _text("") * 2]
    out.append(struct.pack("<i", n))
    for k in range(n):
        out.append(struct.pack("<8f", *rng.random(3), 0, 1, 0, 0, 0))
        kind = k % 4
        b = rng.integers(0, n_bones, 4).tolist()
        w = {0: struct.pack("<h", b[0]), 1: struct.pack("<2hf", b[0], b[1], 0.3),
             2: struct.pack("<4h4f", *b, 0.4, 0.3, 0.2, 0.1),
             3: struct.pack("<2hf9f", b[0], b[1], 0.6, *range(9))}[kind]
        out.append(bytes([kind]) + w + struct.pack("<f", 1.0))
    faces = np.arange(3 * (n // 3), dtype="<i4")
    out.append(struct.pack("<i", len(faces)) + faces.tobytes() + struct.pack("<ii", 0, 0))
    out.append(struct.pack("<i", n_bones))
    for k in range(n_bones):
        out.append(_text(f"bone{k}") * 2 + struct.pack("<3fhiH3f", 0, k, 0, k - 1, 0, 0, 0, 1, 0))
    path.write_bytes(b"".join(out) + struct.pack("<i", 0) * 4)


def write_dae(path: Path, n: int, n_joints: int = 60) -> None:
    rng = np.random.default_rng(0)
    num = lambda a: " ".join(f"{x:.6g}" for x in a)  # noqa: E731
    tri = " ".join(map(str, range(3 * (n // 3))))
    pairs = " ".join(f"{j} {4 * k + i}" for k, js in enumerate(rng.integers(0, n_joints, (n, 4)).tolist())
                     for i, j in enumerate(js))
    mats = " ".join(f"1 0 0 0 0 1 0 {-k} 0 0 1 0 0 0 0 1" for k in range(n_joints))
    nodes = "".join(f'<node id="n{k}" sid="j{k}" name="j{k}" type="JOINT">' for k in range(n_joints))
    acc = '<technique_common><accessor source="#{0}a" count="{1}" stride="{2}"/></technique_common>'
    path.write_text(f"""<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><up_axis>Z_UP</up_axis></asset>
<library_geometries><geometry id="g"><mesh>
<source id="p"><float_array id="pa" count="{3 * n}">{num(rng.random(3 * n))}</float_array>
{acc.format("p", n, 3)}</source>
<vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
<triangles count="{n // 3}"><input semantic="VERTEX" source="#v" offset="0"/><p>{tri}</p></triangles>
</mesh></geometry></library_geometries>
<library_controllers><controller id="c"><skin source="#g">
<source id="j"><Name_array id="ja" count="{n_joints}">{" ".join(f"j{k}" for k in range(n_joints))}</Name_array>
{acc.format("j", n_joints, 1)}</source>
<source id="m"><float_array id="ma" count="{16 * n_joints}">{mats}</float_array>{acc.format("m", n_joints, 16)}</source>
<source id="w"><float_array id="wa" count="{4 * n}">{num(rng.random(4 * n))}</float_array>
{acc.format("w", 4 * n, 1)}</source>
<joints><input semantic="JOINT" source="#j"/><input semantic="INV_BIND_MATRIX" source="#m"/></joints>
<vertex_weights count="{n}"><input semantic="JOINT" source="#j" offset="0"/>
<input semantic="WEIGHT" source="#w" offset="1"/><vcount>{" ".join(["4"] * n)}</vcount><v>{pairs}</v></vertex_weights>
</skin></controller></library_controllers>
<library_visual_scenes><visual_scene id="s">{nodes}{"</node>" * n_joints}
<node id="mesh"><instance_controller url="#c"/></node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#s"/></scene></COLLADA>""")


def best(path: Path, repeat: int) -> float:
    return min(load_times(path, repeat))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus", nargs="?", default=str(Path(__file__).resolve().parents[2] / "shared" / "corpus"))
    ap.add_argument("--vertices", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    fbx = sorted(Path(args.corpus).rglob("*.fbx"))
    fbx_s, fbx_mb = 0.0, 0.0
    for p in fbx:
        try:
            fbx_s += best(p, args.repeat)
        except rigbench.RigbenchError:
            continue
        fbx_mb += p.stat().st_size / 1e6
    fbx_speed = fbx_mb / fbx_s if fbx_s else float("nan")
    print(f"fbx      {len(fbx)} corpus files, {fbx_mb:.1f} MB: {fbx_speed:.1f} MB/s")
    with tempfile.TemporaryDirectory() as tmp:
        for name, writer in (("big.pmx", write_pmx), ("big.dae", write_dae)):
            path = Path(tmp) / name
            writer(path, args.vertices)
            mb = path.stat().st_size / 1e6
            t = best(path, args.repeat)
            print(f"{name:8} {args.vertices} vertices, {mb:.1f} MB: {1e3 * t:.0f} ms, {mb / t:.1f} MB/s; "
                  f"FBX is {fbx_speed / (mb / t):.2f}x as fast per MB (target <= 2)")


if __name__ == "__main__":
    main()
