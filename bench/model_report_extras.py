"""Figures of bench/REPORT_models.md that ``rigbench score`` does not print.

    python bench/model_report_extras.py density OUT PREDS_1 PREDS_2 PREDS_3
    python bench/model_report_extras.py mainbones OUT PREDS [--tau 0.01,0.05]
    python bench/model_report_extras.py subset OUT PREDS RESULTS.parquet [RESULTS.parquet ...]
    python bench/model_report_extras.py teacher OUT RUN [--n 16] [--split test]

density:   mean / median generated joint count per folder of predictions
           (``rigbench predict --density 1|2|3``), beside the ground truth of
           the same assets.
mainbones: for predictions made with ``--main-bones gt --cls humanoid-aux``:
           how many given main joints came back (main group, within one
           coordinate bin), how many auxiliary joints were added (groups > 0,
           read from the ``group<s>_joint<k>`` names ``rigbench predict``
           writes) and the auxiliary-joint F1 (predicted auxiliary joints vs
           ground-truth auxiliary joints, ``rigbench.benchmark.metrics.f1``),
           over the assets whose ground truth has auxiliary joints.
subset:    means of ``rigbench score`` per-asset results over the assets
           that have a prediction in PREDS (a model predicted with --limit N is
           compared with the baselines on the same N assets).
teacher:   teacher-forced next-token accuracy of a run on the first N assets of a
           split, per slot of the 6-token joint tuple (x y z px py pz) and for the
           other tokens (GROUP, EOS): exact, within one bin, mean NLL; and the
           probability the model gives EOS where the sequence really ends.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from rigbench.benchmark.metrics import f1
from rigbench.models.data import iter_rows, skeleton_groups, split_files
from rigbench.tokenization.orders import joint_groups


def _gt(out: Path, split: str) -> dict[str, dict]:
    return {r["asset_id"]: r for r in iter_rows(split_files(out, split))}


def _pred(path: Path) -> tuple[np.ndarray, np.ndarray]:
    obj = json.loads(path.read_text())
    groups = np.array([int(n.split("_")[0][5:]) for n in obj["names"]])
    return np.asarray(obj["joints"], float).reshape(-1, 3), groups


def density(out: Path, folders: list[Path], split: str) -> None:
    gt = _gt(out, split)
    for folder in folders:
        files = sorted(folder.glob("*.json"))
        n = np.array([len(json.loads(p.read_text())["joints"]) for p in files])
        g = np.array([len(gt[p.stem]["parents"]) for p in files])
        print(f"{folder.name:14s} assets {len(n):4d}  generated joints mean {n.mean():6.1f} median {np.median(n):6.1f}"
              f"  (GT of the same assets: mean {g.mean():6.1f})")


def mainbones(out: Path, folder: Path, split: str, taus: list[float], bins: int) -> None:
    gt = _gt(out, split)
    kept, given, added, gt_aux, scores, n, hum = 0, 0, [], [], {t: [] for t in taus}, 0, []
    for p in sorted(folder.glob("*.json")):
        row = gt[p.stem]
        labels, _ = skeleton_groups(row)
        groups, _ = joint_groups(labels, len(labels), row["category"])
        if not (groups > 0).any():
            continue
        n += 1
        hum.append(row["category"] == "humanoid")
        joints = np.asarray(row["joints"], float)
        pj, pg = _pred(p)
        main = joints[groups == 0]
        pm = pj[pg == 0]
        given += len(main)
        if len(pm):
            d = np.linalg.norm(main[:, None] - pm[None], axis=2).min(1)
            kept += int((d <= np.sqrt(3) / bins).sum())  # within one bin's diagonal: quantised, not moved
        added.append(int((pg > 0).sum()))
        gt_aux.append(int((groups > 0).sum()))
        for t in taus:
            scores[t].append(float(f1(pj[pg > 0], joints[groups > 0], t)) if (pg > 0).any() else 0.0)
    print(f"assets with GT auxiliary joints: {n}")
    print(f"main joints given {given}, kept (within one bin) {kept} ({100 * kept / max(given, 1):.1f}%)")
    print(f"auxiliary joints added per asset: mean {np.mean(added):.1f} (GT mean {np.mean(gt_aux):.1f}); "
          f"assets with none added: {sum(a == 0 for a in added)}")
    hum = np.array(hum, bool)
    for t in taus:
        v = np.array(scores[t])
        print(f"auxiliary-joint F1 @ tau {t}: {v.mean():.3f} (humanoid {v[hum].mean() if hum.any() else np.nan:.3f}"
              f" over {hum.sum()}, other categories {v[~hum].mean() if (~hum).any() else np.nan:.3f}"
              f" over {(~hum).sum()})")


def subset(preds: Path, results: list[Path]) -> None:
    import pyarrow.parquet as pq

    ids = {p.stem for p in preds.glob("*.json")}
    fails = sum(1 for line in (preds / "failures.jsonl").read_text().splitlines() if line.strip()) \
        if (preds / "failures.jsonl").is_file() else 0
    print(f"{len(ids)} assets predicted in {preds} ({fails} failed generations, scored as failures)")
    for r in results:
        t = pq.read_table(r).to_pydict()
        keep = [i for i, a in enumerate(t["asset_id"]) if a in ids or a in _failed_ids(preds)]
        cells = "  ".join(f"{m} {np.mean([t[m][i] for i in keep]):.4f}" for m in ("f1@0.01", "precision@0.01",
                                                                                    "recall@0.01", "cd_j2j"))
        joints = np.mean([t["n_pred_joints"][i] for i in keep])
        print(f"{r.stem:18s} n={len(keep):4d}  {cells}  pred joints {joints:.1f}")


def _failed_ids(preds: Path) -> set[str]:
    f = preds / "failures.jsonl"
    return {json.loads(line)["asset_id"] for line in f.read_text().splitlines() if line.strip()} if f.is_file() \
        else set()


def teacher(out: Path, run: Path, split: str, n: int) -> None:
    import torch

    from rigbench.models.data import collate, example_from_row
    from rigbench.models.train import load_run
    from rigbench.tokenization import get_tokenizer

    model, meta = load_run(run)
    model.eval()
    tok = get_tokenizer(meta["tokenizer"]["name"], bins=meta["tokenizer"]["bins"])
    rng = np.random.default_rng(0)
    hit, near, nll, cnt = np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(7)
    p_eos = []
    for k, row in enumerate(iter_rows(split_files(out, split))):
        if k == n:
            break
        b = collate([example_from_row(row, tok, model.config.n_points, rng, None)], tok.vocab.pad)
        with torch.no_grad():
            logits, _, _ = model(b["points"], b["normals"], b["cls"], b["n_joints"], b["idx"], None)
        lp = torch.log_softmax(logits[0].float(), -1).numpy()
        tgt = b["targets"][0].numpy()
        coord = tgt < tok.bins
        slot = np.where(coord, (np.cumsum(coord) - 1) % 6, 6)
        pred = lp.argmax(-1)
        for s in range(7):
            m = slot == s
            cnt[s] += m.sum()
            hit[s] += (pred[m] == tgt[m]).sum()
            near[s] += (np.abs(pred[m] - tgt[m]) <= 1).sum() if s < 6 else 0
            nll[s] -= lp[np.flatnonzero(m), tgt[m]].sum()
        p_eos.append(float(np.exp(lp[-1, tok.vocab.eos])))
    names = ["x", "y", "z", "px", "py", "pz", "other"]
    for s in range(7):
        print(f"{names[s]:6s} tokens {int(cnt[s]):6d}  exact {hit[s] / cnt[s]:.3f}  within 1 bin "
              f"{near[s] / cnt[s] if s < 6 else float('nan'):.3f}  NLL {nll[s] / cnt[s]:.3f}")
    print(f"p(EOS) where the sequence ends: median {np.median(p_eos):.3f}, mean {np.mean(p_eos):.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["density", "mainbones", "subset", "teacher"])
    ap.add_argument("out", type=Path)
    ap.add_argument("preds", type=Path, nargs="+")
    ap.add_argument("--split", default="test")
    ap.add_argument("--tau", default="0.01,0.05")
    ap.add_argument("--bins", type=int, default=128)
    ap.add_argument("--n", type=int, default=16)
    a = ap.parse_args()
    if a.what == "teacher":
        teacher(a.out, a.preds[0], a.split, a.n)
    elif a.what == "subset":
        subset(a.preds[0], a.preds[1:])
    elif a.what == "density":
        density(a.out, a.preds, a.split)
    else:
        mainbones(a.out, a.preds[0], a.split, [float(t) for t in a.tau.split(",")], a.bins)


if __name__ == "__main__":
    main()
