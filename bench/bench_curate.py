"""Curation benchmark: per-stage CPU before/after, fixed cost, assets/s, peak RSS, disk, scale.

Usage: python bench/bench_curate.py [--corpus DIR] [--synth N] [--workers 1,2] [--baseline DIR]
                                    [--sections stages,fixed,scale,disk] [--rounds 3] [--no-bytecode]

``--baseline DIR``: a checkout of an older rigbench (e.g. ``git worktree add
/tmp/base <commit>``). Every "before / after" figure runs both trees in this
one run, alternating (``--rounds`` times, best kept), so both see the same
machine load. CPU time is the figure to compare on a shared machine.

Sections:

- stages: per-file CPU ms per stage (hash, load, filters, category,
  sampling, fingerprint, cache write, shard write) over the accepted corpus
  FBX/GLB inputs, in a fresh interpreter per tree, and their sum: the
  per-file work;
- fixed: ``rigbench curate`` over the first 20 corpus FBX/GLB files with one
  worker: wall time, the per-file work inside the worker (manifest
  ``total_s``) and wall - work (start-up, imports, worker start, shards,
  report); the CPU of the whole process tree (steadier on a loaded
  machine); the same on one tiny file, and ``rigbench --help``;
- scale: assets/s and peak RSS (largest process, and the whole tree) at
  each worker count, on the corpus and on N synthetic assets (with defects:
  each defect's reason is checked against the expected one);
- disk: the synthetic set curated and split: the dataset folder against one
  copy of its rows, and an extrapolation to 82,633 accepted assets (CPU
  hours at N workers, GB on disk).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]
PAPER_ACCEPTED, PAPER_INPUTS = 82_633, 150_000  # the paper's curated set, out of 150,000+ inputs


def _proc_table() -> dict[int, tuple[int, int, float]]:
    """pid -> (parent pid, RSS bytes, CPU seconds) of every process (Linux /proc)."""
    page, tick = os.sysconf("SC_PAGE_SIZE"), os.sysconf("SC_CLK_TCK")
    out = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                f = fh.read().rsplit(")", 1)[1].split()
            out[int(entry)] = (int(f[1]), int(f[21]) * page, (int(f[11]) + int(f[12])) / tick)
        except (OSError, IndexError, ValueError):
            continue
    return out


def _tree(pid: int, table: dict[int, tuple[int, int, float]]) -> list[int]:
    children: dict[int, list[int]] = {}
    for p, (ppid, _, _) in table.items():
        children.setdefault(ppid, []).append(p)
    found, stack = [], [pid]
    while stack:
        p = stack.pop()
        found.append(p)
        stack.extend(children.get(p, []))
    return found


# Where the child processes keep compiled bytecode (None: as this environment says). A
# user's install has its modules compiled (pip writes .pyc files; Python writes them on
# first import); with PYTHONDONTWRITEBYTECODE set, as on some shared machines, every run
# compiles rigbench's sources again in the parent and in the fork server (~0.2 s each).
PYCACHE: Path | None = None


def run(cmd: list[str], tree: Path) -> dict:
    """Run ``cmd`` with ``tree``'s rigbench; wall s, CPU s of its process tree, peak RSS (tree, one process)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if PYCACHE is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(PYCACHE)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tree, env=env)
    stats = {"peak_tree": 0, "peak_proc": 0, "cpu": {}}

    def poll() -> None:
        while proc.poll() is None:
            table = _proc_table()
            pids = _tree(proc.pid, table)
            stats["peak_tree"] = max(stats["peak_tree"], sum(table[p][1] for p in pids if p in table))
            for p in pids:
                if p in table:
                    stats["peak_proc"] = max(stats["peak_proc"], table[p][1])
                    stats["cpu"][p] = max(stats["cpu"].get(p, 0.0), table[p][2])
            time.sleep(0.02)

    th = threading.Thread(target=poll, daemon=True)
    th.start()
    stdout, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    th.join()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd[:4])} failed ({proc.returncode}): {stderr.strip()[-500:]}")
    return {"wall": wall, "cpu": sum(stats["cpu"].values()), "peak_tree": stats["peak_tree"],
            "peak_proc": stats["peak_proc"], "stdout": stdout}


def curate(raw: Path, out: Path, args: list[str], tree: Path = ROOT) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    r = run([sys.executable, "-m", "rigbench.cli", "curate", str(raw), str(out), *args], tree)
    m = pq.read_table(out / "manifest.parquet").to_pylist()
    r["inputs"] = sum(1 for x in m if x["total_s"] is not None)
    r["work"] = sum(x["total_s"] or 0 for x in m)
    return r


def _du(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _fbx_glb_raw(corpus: Path, tmp: Path, limit: int | None = None) -> Path:
    """A folder of symlinks to the corpus's Quaternius FBX and GLB files (never copies)."""
    raw = tmp / f"fbx-glb-{limit or 'all'}"
    files = sorted(corpus.glob("quaternius-fbx/*/*.fbx")) + sorted(corpus.glob("quaternius-glb/*/*.glb"))
    if limit:  # half FBX, half GLB
        fbx = [f for f in files if f.suffix == ".fbx"][: limit // 2]
        files = fbx + [f for f in files if f.suffix == ".glb"][: limit - len(fbx)]
    raw.mkdir(exist_ok=True)
    for f in files:
        link = raw / f"{f.parent.name}__{f.name}"
        if not link.exists():
            link.symlink_to(f)
    return raw


def _trees(baseline: str | None) -> list[tuple[str, Path]]:
    return ([("before", Path(baseline).resolve())] if baseline else []) + [("after", ROOT)]


def stages(raw: Path, limit: int = 300, repeats: int = 3, quiet: bool = False) -> dict[str, float]:
    """Per-stage times over the accepted assets among the first ``limit`` inputs, in this process.

    Returns CPU ms per accepted asset per stage (and ``n``). Every stage
    a file goes through beyond loading, as the pipeline runs it: the
    parent's input hash, the worker's filters, category, sampling
    (with normalizing) and fingerprint, the worker's cache write (row build
    included) and the parent's shard write. Each stage's time is its best
    of ``repeats`` runs (the machine may be shared). Overhead = the sum of
    the stages beyond loading / load.
    """
    import tempfile as _tempfile
    from functools import partial

    from rigbench.curation.cache import ResultCache
    from rigbench.curation.dedup import fingerprint
    from rigbench.curation.discover import discover
    from rigbench.curation.filters import filter_asset
    from rigbench.curation.mesh import triangle_terms
    from rigbench.curation.pipeline import _hash_input
    from rigbench.curation.sampling import sample_surface, seed_for
    from rigbench.curation.work import FileTask, WorkConfig, _curate_asset, _load, warm_up
    try:
        from rigbench.dataset.shards import write_shards
    except ImportError:  # a tree from before the package floors (the shard writer was in curation)
        from rigbench.curation.shards import write_shards
    try:  # what the pipeline runs: the skeleton, the file's own names and the mesh (issue 14)
        from rigbench.semantics.categories import explain_category
        from rigbench.semantics.lexicon import source_names

        def categorize(sk, path, vertices):
            return explain_category(sk, source_names(path), vertices)
    except ImportError:  # an older tree: the skeleton alone
        try:
            from rigbench.semantics.categories import infer_category
        except ImportError:  # from before the package floors
            from rigbench.curation.categories import infer_category

        def categorize(sk, path, vertices):
            return infer_category(sk)

    def best(fn):  # ((best wall seconds, best CPU seconds of this process), last value)
        times, cpus, out = [], [], None
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            out = fn()
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        return (min(times), min(cpus)), out

    cfg = WorkConfig()
    warm_up(cfg)
    names = ("hash", "load", "filters", "category", "sampling", "fingerprint", "cache write", "shard write")
    tot = dict.fromkeys(names, 0.0)
    cpu = dict.fromkeys(names, 0.0)  # the same, in CPU time: steadier where other jobs share the cores
    accepted = []
    with _tempfile.TemporaryDirectory(prefix="bench_stages_") as tmp:
        cache = ResultCache(Path(tmp), "bench")
        for item in discover(raw).inputs[:limit]:
            t_hash, cid = best(lambda item=item: _hash_input(item))
            task = FileTask(item.path, item.abspath, item.format, cid, item.by_content, item.note)
            try:
                t_load, assets = best(lambda task=task: _load(task, cfg))
                asset = assets[0]
            except Exception:
                continue
            t_filt, verdict = best(lambda asset=asset: filter_asset(asset, cfg.filter_config()))
            if verdict.rejected:
                continue
            sk = verdict.asset.skeleton
            t_cat, _ = best(lambda sk=sk, a=verdict.asset, p=task.path: categorize(sk, p, a.vertices))

            def sample(a=verdict.asset):  # as work._curate_asset: normalize, per-face terms, sample
                frame = tuple(a.normalization.apply(x) for x in (a.skeleton.joints, a.vertices))
                terms = triangle_terms(frame[1], a.faces)
                sample_surface(frame[1], a.faces, n=cfg.points, seed=seed_for(a.asset_id), terms=terms)
                return frame, terms
            t_samp, (frame, terms) = best(sample)
            t_fp, _ = best(lambda a=verdict.asset, frame=frame, terms=terms: fingerprint(a, frame=frame, terms=terms))
            result = _curate_asset(task, cfg, asset, t_load[0])  # the row to cache (its stages timed above)
            if result.row is None:
                continue
            t_put, _ = best(lambda result=result: cache.put(result))
            result.row = None
            accepted.append(result)
            for k, dt in zip(names, (t_hash, t_load, t_filt, t_cat, t_samp, t_fp, t_put)):
                tot[k] += dt[0]
                cpu[k] += dt[1]
        accepted.sort(key=lambda r: r.asset_id)
        rows = [(r.row_bytes or 0, partial(cache.row, r.content_id),
                 {"source": r.path, "group_id": "g-0", "category": r.category,
                  "category_confidence": r.category_confidence, "category_source": r.category_source})
                for r in accepted]
        (tot["shard write"], cpu["shard write"]), _ = best(lambda: write_shards(Path(tmp), iter(rows), 256 << 20))
    n = len(accepted)
    if n and not quiet:
        beyond = sum(v for k, v in tot.items() if k != "load")
        print(f"per-stage ms/asset over {n} accepted assets (in-process, best of {repeats}): "
              + ", ".join(f"{k} {1e3 * v / n:.2f}" for k, v in tot.items())
              + f"; beyond load {1e3 * beyond / n:.2f} ms = {beyond / tot['load']:.0%} of load (target < 20%)")
        beyond = sum(v for k, v in cpu.items() if k != "load")
        print("  the same in CPU ms/asset: " + ", ".join(f"{k} {1e3 * v / n:.2f}" for k, v in cpu.items())
              + f"; beyond load {1e3 * beyond / n:.2f} ms = {beyond / cpu['load']:.0%} of load")
    return {"n": n, **{k: 1e3 * v / max(n, 1) for k, v in cpu.items()}}


def stage_compare(raw: Path, trees: list[tuple[str, Path]], rounds: int) -> None:
    """Per-file CPU ms per stage, each tree in its own interpreter, alternating; best of ``rounds``."""
    best: dict[str, dict[str, float]] = {}
    for _ in range(rounds):
        for name, tree in trees:
            r = run([sys.executable, str(ROOT / "bench" / "bench_curate.py"), "--stages-json", str(raw)], tree)
            got = json.loads(r["stdout"].strip().splitlines()[-1])
            best[name] = {k: min(v, best.get(name, {}).get(k, v)) for k, v in got.items()}
    names = [n for n in best["after"] if n != "n"]
    print(f"\n== per-file CPU ms per stage, {int(best['after']['n'])} accepted corpus FBX/GLB "
          f"(best of {rounds} runs per tree, alternating)")
    print(f"{'stage':>12} " + " ".join(f"{n:>8}" for n, _ in trees) + ("   ratio" if len(trees) > 1 else ""))
    for k in [*names, "total"]:
        vals = [sum(best[n][x] for x in names) if k == "total" else best[n][k] for n, _ in trees]
        ratio = f" {vals[0] / vals[-1]:6.2f}x" if len(vals) > 1 and vals[-1] > 0 else ""
        print(f"{k:>12} " + " ".join(f"{v:8.2f}" for v in vals) + ratio)


def fixed_cost(raw20: Path, trees: list[tuple[str, Path]], rounds: int, tmp: Path) -> None:
    """``rigbench curate`` on 20 files (1 worker): wall, per-file work, wall - work; a 1-file run; ``--help``.

    The per-file work is the manifest's ``total_s`` (wall inside the worker).
    The fixed cost proper is measured on a run over one tiny file (no asset):
    interpreter, imports, fork server, worker warm-up, shards, report; its
    CPU is the CPU of the whole process tree.
    """
    one = tmp / "one-file"
    one.mkdir(exist_ok=True)
    (one / "x.obj").write_text("v 0 0 0\n")
    for name, tree in trees:  # untimed: compiles the bytecode (see PYCACHE), loads the files into the page cache
        curate(raw20, tmp / f"fixed-{name}", ["--workers", "1"], tree)
    print(f"\n== fixed cost: rigbench curate on {len(list(raw20.iterdir()))} corpus files, 1 worker "
          f"(best of {rounds}, alternating); and on 1 tiny file; and --help")
    print(f"{'tree':>7} {'wall s':>7} {'work s':>7} {'wall-work':>9} {'CPU s':>6} {'1-file wall':>11} "
          f"{'1-file CPU':>10} {'--help wall':>11} {'--help CPU':>10}")
    best: dict[str, dict[str, float]] = {}
    for _ in range(rounds):
        for name, tree in trees:
            r = curate(raw20, tmp / f"fixed-{name}", ["--workers", "1"], tree)
            o = curate(one, tmp / f"fixed1-{name}", ["--workers", "1"], tree)
            h = run([sys.executable, "-m", "rigbench.cli", "--help"], tree)
            row = {"wall": r["wall"], "work": r["work"], "fixed": r["wall"] - r["work"], "cpu": r["cpu"],
                   "one": o["wall"], "one_cpu": o["cpu"], "help": h["wall"], "help_cpu": h["cpu"]}
            best[name] = {k: min(v, best.get(name, {}).get(k, v)) for k, v in row.items()}
    for name, _ in trees:
        b = best[name]
        print(f"{name:>7} {b['wall']:7.2f} {b['work']:7.2f} {b['fixed']:9.2f} {b['cpu']:6.2f} {b['one']:11.2f} "
              f"{b['one_cpu']:10.2f} "
              f"{b['help']:11.2f} {b['help_cpu']:10.2f}")


def scale(name: str, raw: Path, workers: list[int], tmp: Path, extra: list[str]) -> dict:
    """assets/s, CPU per input and peak RSS at each worker count (this tree)."""
    print(f"\n== scale, {name}: {raw}")
    print(f"{'workers':>7} {'inputs':>6} {'wall s':>7} {'assets/s':>8} {'CPU s':>7} {'CPU ms/input':>12} "
          f"{'peak MB, largest process':>24} {'peak MB, tree':>13}")
    last = {}
    for w in workers:
        r = curate(raw, tmp / f"{name}-w{w}", ["--workers", str(w), *extra])
        n = r["inputs"]
        print(f"{w:7d} {n:6d} {r['wall']:7.2f} {n / r['wall']:8.1f} {r['cpu']:7.1f} {1e3 * r['cpu'] / n:12.1f} "
              f"{r['peak_proc'] / 2**20:24.0f} {r['peak_tree'] / 2**20:13.0f}")
        last = {**r, "out": tmp / f"{name}-w{w}", "workers": w}
    return last


def disk(raw: Path, trees: list[tuple[str, Path]], tmp: Path, scale_run: dict | None) -> None:
    """The synth set curated then split: folder size against one copy of the rows; extrapolation."""
    print(f"\n== disk: {raw.name} curated and split (1 copy of the rows = the curated shards)")
    print(f"{'tree':>7} {'rows MB':>8} {'folder MB':>9} {'ratio':>6} {'cache MB':>8} {'accepted':>8}")
    per_row = None
    for name, tree in trees:
        out = tmp / f"disk-{name}"
        curate(raw, out, ["--workers", "2"], tree)
        rows = _du(out / "shards")
        run([sys.executable, "-m", "rigbench.cli", "split", str(out), "--stratify"], tree)
        accepted = json.loads((out / "index.json").read_text())["counts"]["accepted"]
        total, cache = _du(out), _du(out / ".cache") if (out / ".cache").exists() else 0
        print(f"{name:>7} {rows / 1e6:8.1f} {total / 1e6:9.1f} {total / rows:6.2f} {cache / 1e6:8.1f} {accepted:8d}")
        per_row = total / max(1, accepted)
    if scale_run and per_row:
        cpu_in = scale_run["cpu"] / scale_run["inputs"]
        hours = cpu_in * PAPER_INPUTS / 3600
        print(f"\nextrapolation to {PAPER_ACCEPTED:,} accepted of {PAPER_INPUTS:,} inputs, from the last scale run "
              f"({scale_run['inputs']} inputs, {scale_run['workers']} workers; {1e3 * cpu_in:.1f} CPU ms per input):")
        print(f"  CPU {hours:.1f} h; wall at 1/8/32/128 workers: "
              + ", ".join(f"{hours / n:.2f} h" for n in (1, 8, 32, 128))
              + f"; disk {per_row * PAPER_ACCEPTED / 1e9:.1f} GB (folder bytes per accepted asset x {PAPER_ACCEPTED:,};"
                " synthetic meshes, so an estimate)")


def check_synth(raw: Path, out: Path) -> None:
    expected = {r["file"]: r for r in pq.read_table(raw / "synth_manifest.parquet").to_pylist()}
    got = {r["path"]: r for r in pq.read_table(out / "manifest.parquet").to_pylist()}
    ok_defect = bad_defect = clean_ok = 0
    problems = []
    for f, e in sorted(expected.items()):
        r = got.get(f)
        if r is None:
            problems.append(f"{f}: not in the manifest")
            continue
        if e["expected_reason"]:
            if r["status"] != "accepted" and r["reason"] == e["expected_reason"]:
                ok_defect += 1
            else:
                bad_defect += 1
                problems.append(f"{f}: defect {e['defect']} expected {e['expected_reason']}, got {r['status']} "
                                f"{r['reason']} ({(r['detail'] or '')[:90]})")
        elif r["status"] == "accepted":
            clean_ok += 1
        else:
            problems.append(f"{f}: clean asset {r['status']} {r['reason']} ({(r['detail'] or '')[:90]})")
    n_clean = sum(1 for e in expected.values() if not e["expected_reason"])
    print(f"synth verdicts: {ok_defect}/{ok_defect + bad_defect} defects rejected with the expected reason; "
          f"{n_clean - clean_ok}/{n_clean} clean assets rejected")
    for p in problems[:15]:
        print("  ", p)
    if len(problems) > 15:
        print(f"   ... {len(problems) - 15} more")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared" / "corpus"))
    ap.add_argument("--synth", type=int, default=2000, help="synthetic assets for the scale section (0: skip)")
    ap.add_argument("--disk-synth", type=int, default=300, help="synthetic assets for the disk section")
    ap.add_argument("--defects", type=float, default=0.2)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--timeout", default="120")
    ap.add_argument("--baseline", help="an older rigbench checkout to compare against (before / after)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--no-bytecode", action="store_true",
                    help="leave PYTHONDONTWRITEBYTECODE as it is (default: children cache bytecode under a "
                         "temporary prefix, as an installed rigbench has it)")
    ap.add_argument("--sections", default="stages,fixed,scale,disk")
    ap.add_argument("--stages-json", help=argparse.SUPPRESS)  # internal: one tree's stage CPU as JSON
    args = ap.parse_args()
    if args.stages_json:
        print(json.dumps(stages(Path(args.stages_json), repeats=2, quiet=True)))
        return
    sections = set(args.sections.split(","))
    workers = [int(w) for w in args.workers.split(",")]
    trees = _trees(args.baseline)
    corpus = Path(args.corpus)
    extra = ["--timeout", args.timeout]
    tmp = Path(tempfile.mkdtemp(prefix="bench_curate_"))
    global PYCACHE
    if not args.no_bytecode:
        PYCACHE = tmp / "pycache"
    try:
        if corpus.is_dir() and "stages" in sections:
            stage_compare(_fbx_glb_raw(corpus, tmp), trees, args.rounds)
        if corpus.is_dir() and "fixed" in sections:
            fixed_cost(_fbx_glb_raw(corpus, tmp, 20), trees, args.rounds, tmp)
        last = None
        if "scale" in sections:
            if corpus.is_dir():
                scale("corpus", corpus, workers, tmp, extra)
            if args.synth:
                raw = synth(tmp / "synth-raw", args.synth, args.defects)
                last = scale(f"synth-{args.synth}", raw, workers, tmp, extra)
                check_synth(raw, last["out"])
                shutil.rmtree(tmp / "synth-raw", ignore_errors=True)
        if "disk" in sections and args.disk_synth:
            disk(synth(tmp / "disk-raw", args.disk_synth, 0.0), trees, tmp, last)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def synth(raw: Path, n: int, defects: float) -> Path:
    t0 = time.perf_counter()
    run([sys.executable, "-m", "rigbench.cli", "synth", str(raw), "--n", str(n), "--defects", str(defects),
         "--seed", "7"], ROOT)
    print(f"\n(synth: {n} assets written in {time.perf_counter() - t0:.1f} s)")
    return raw


if __name__ == "__main__":
    main()
