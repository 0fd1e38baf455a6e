"""Curation benchmark: assets/s with 1 and 2 workers, peak memory, overhead beyond loading.

Usage: python bench/bench_curate.py [--corpus DIR] [--synth N] [--workers 1,2] [--ray]

For the shared corpus and (when ``rigbench synth`` is available) N synthetic
assets with injected defects, runs ``rigbench curate`` as a subprocess into
a fresh folder once per worker count and prints:

- assets/s: asset inputs (files handed to a loader) / wall seconds of the
  command, start-up included;
- peak memory: the largest summed RSS of the command's process tree
  (parent, fork server, workers), polled every 20 ms;
- work beyond loading: sum over files of (per-file total - load) / sum of
  load, from the manifest's timings (filters, categories, sampling,
  fingerprint inside the workers);
- startup: wall time of a run over one tiny file (interpreter, imports,
  fork server, worker warm-up): paid once per run, whatever its size;
- pipeline overhead: (wall - startup) x workers - sum of per-file totals
  (hashing, IPC, cache writes, shards, manifest, report), per asset and as
  a fraction of the load time;
- per-stage in-process times (hash, load, filters, category, sampling,
  fingerprint, cache write, shard write) over the accepted assets among
  the first 300 inputs, and their sum beyond loading as a fraction of the
  load time (the acceptance target: under 20%); the same in CPU time;
- resume: a rerun over the finished folder (everything from the cache);
- for synth: each injected defect's manifest reason against the expected
  one, and clean assets rejected (should be 0).
"""

from __future__ import annotations

import argparse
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


def _tree_rss(pid: int) -> int:
    """Summed RSS in bytes of ``pid`` and all its descendants (Linux /proc)."""
    children: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
            children.setdefault(int(fields[1]), []).append(int(entry))
            rss[int(entry)] = int(fields[21]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, IndexError, ValueError):
            continue
    total, stack = 0, [pid]
    while stack:
        p = stack.pop()
        total += rss.get(p, 0)
        stack.extend(children.get(p, []))
    return total


def run_curate(raw: Path, out: Path, args: list[str]) -> tuple[float, int, str]:
    """(wall seconds, peak tree RSS bytes, summary line) of one ``rigbench curate``."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "rigbench.cli", "curate", str(raw), str(out), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    peak = [0]

    def poll() -> None:
        while proc.poll() is None:
            peak[0] = max(peak[0], _tree_rss(proc.pid))
            time.sleep(0.02)

    th = threading.Thread(target=poll, daemon=True)
    th.start()
    stdout, stderr = proc.communicate()
    wall = time.perf_counter() - t0
    th.join()
    if proc.returncode != 0:
        raise SystemExit(f"curate failed ({proc.returncode}): {stderr.strip()[-500:]}")
    return wall, peak[0], stdout.strip().splitlines()[-1]


def startup_seconds(tmp: Path, w: int, extra: list[str]) -> float:
    """Wall time of a run over one tiny file: the fixed cost (interpreter, imports, fork server, warm-up)."""
    raw = tmp / "one"
    raw.mkdir(exist_ok=True)
    (raw / "x.obj").write_text("v 0 0 0\n")
    shutil.rmtree(tmp / "one-out", ignore_errors=True)
    return run_curate(raw, tmp / "one-out", ["--workers", str(w), *extra])[0]


def bench(name: str, raw: Path, workers: list[int], tmp: Path, extra: list[str]) -> Path:
    print(f"\n== {name}: {raw}")
    print(f"{'workers':>7} {'assets':>6} {'wall s':>7} {'assets/s':>8} {'peak MB':>8} {'load ms':>8} "
          f"{'beyond load':>11} {'startup s':>9} {'pipeline ms/asset':>17} {'pipeline/load':>13}")
    out = tmp
    for w in workers:
        out = tmp / f"{name}-w{w}"
        start = startup_seconds(tmp, w, extra)
        wall, peak, _ = run_curate(raw, out, ["--workers", str(w), *extra])
        m = pq.read_table(out / "manifest.parquet").to_pylist()
        timed = [r for r in m if r["total_s"] is not None]
        n = len(timed)
        load = sum(r["load_s"] or 0 for r in timed)
        total = sum(r["total_s"] for r in timed)
        # Beyond the per-file work and the fixed start-up: hashing, IPC, cache, shards, report.
        pipeline = max(0.0, (wall - start) * w - total)
        print(f"{w:7d} {n:6d} {wall:7.2f} {n / wall:8.1f} {peak / 2**20:8.0f} {1e3 * load / n:8.1f} "
              f"{(total - load) / load:11.0%} {start:9.2f} {1e3 * pipeline / n:17.1f} {pipeline / load:13.0%}")
    wall, _, line = run_curate(raw, out, ["--workers", str(workers[-1]), *extra])
    print(f"resume (all cached): {wall:.2f} s  [{line}]")
    return out


def stages(raw: Path, limit: int = 300, repeats: int = 3) -> None:
    """Per-stage times over the accepted assets among the first ``limit`` inputs, in this process.

    Every stage a file goes through beyond loading, as the pipeline runs
    it: the parent's input hash, the worker's filters, category, sampling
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
    from rigbench.dataset.shards import write_shards
    from rigbench.semantics.categories import infer_category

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
            t_cat, _ = best(lambda sk=sk: infer_category(sk))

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
    if n:
        beyond = sum(v for k, v in tot.items() if k != "load")
        print(f"per-stage ms/asset over {n} accepted assets (in-process, best of {repeats}): "
              + ", ".join(f"{k} {1e3 * v / n:.2f}" for k, v in tot.items())
              + f"; beyond load {1e3 * beyond / n:.2f} ms = {beyond / tot['load']:.0%} of load (target < 20%)")
        beyond = sum(v for k, v in cpu.items() if k != "load")
        print("  the same in CPU ms/asset: " + ", ".join(f"{k} {1e3 * v / n:.2f}" for k, v in cpu.items())
              + f"; beyond load {1e3 * beyond / n:.2f} ms = {beyond / cpu['load']:.0%} of load")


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
    ap.add_argument("--synth", type=int, default=500, help="synthetic assets (0: skip)")
    ap.add_argument("--defects", type=float, default=0.2)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--timeout", default="120")
    args = ap.parse_args()
    workers = [int(w) for w in args.workers.split(",")]
    tmp = Path(tempfile.mkdtemp(prefix="bench_curate_"))
    try:
        extra = ["--timeout", args.timeout]
        if Path(args.corpus).is_dir():
            bench("corpus", Path(args.corpus), workers, tmp, extra)
            stages(Path(args.corpus))
        if args.synth:
            raw = tmp / "synth-raw"
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "rigbench.cli", "synth", str(raw), "--n", str(args.synth),
                                  "--defects", str(args.defects), "--seed", "7"], capture_output=True, text=True,
                                 cwd=ROOT)
            if res.returncode != 0:
                print(f"\nsynth unavailable ({res.stderr.strip().splitlines()[-1:]}); skipping synthetic assets")
            else:
                print(f"\n(synth: {args.synth} assets written in {time.perf_counter() - t0:.1f} s)")
                out = bench("synth", raw, workers, tmp, extra)
                stages(raw)
                check_synth(raw, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
