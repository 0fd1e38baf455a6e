"""A trained run -> one rigbench JSON prediction per asset of a split.

``predict(run, data, out, split="test")`` writes ``out/<asset_id>.json``
``{"joints", "parents", "names"}`` in the normalized frame (the frame of the
shards and of ``rigbench score``), and ``out/failures.jsonl`` for assets
whose generation could not be decoded (scored as failures: no file).

Controls: ``density`` 1..K (the level, hard) or ``"auto"`` (the aux head's
guess from the shape); ``cls`` a class name of ``CLS_NAMES``, its index, or
``"auto"``; ``main_bones`` ``None``, ``"gt"`` (the split's own main bones,
labelled as in training) or a path: a folder of ``<asset_id>.json`` files or
one JSON file for every asset, ``{"joints", "parents"}`` in the normalized
frame. ``constrain_density`` makes the grammar keep the joint count inside
the chosen (or inferred) level's interval (its learned edges): EOS only once
the count passes the lower edge, forced at the upper. Off, the density
token only conditions the model, as in the paper. Given main bones are tokenized with the run's (semantic) scheme and
prefixed; the model generates the remaining groups (pass ``cls="humanoid-aux"``:
``humanoid-main`` asks for main bones only, i.e. an EOS right after them).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..dataset.outputs import FAILURES, prepare_predictions_dir
from ..errors import RigbenchError
from ..skeleton import Skeleton
from ..tokenization import get_tokenizer
from ..tokenization.tokenizers import JointPairTokenizer
from .data import CLS_NAMES, iter_rows, skeleton_groups, split_files
from .generate import JointGrammar, generate
from .train import check_run_data, load_run

__all__ = ["PredictSummary", "level_range", "predict", "resolve_cls", "resolve_density"]


@dataclass(frozen=True)
class PredictSummary:
    written: int
    failed: int
    mean_joints: float
    out: Path


def resolve_cls(cls: str) -> int | None:
    """``"auto"`` -> None; a name of ``CLS_NAMES`` or its index -> the index."""
    if cls == "auto":
        return None
    if cls in CLS_NAMES:
        return CLS_NAMES.index(cls)
    if cls.isdigit() and int(cls) < len(CLS_NAMES):
        return int(cls)
    raise RigbenchError(f"--cls {cls!r}: expected auto, one of {list(CLS_NAMES)} or 0..{len(CLS_NAMES) - 1}")


def resolve_density(density: str, levels: int) -> int | None:
    """``"auto"`` -> None; ``"1"``..``"K"`` -> the 0-based level."""
    if density == "auto":
        return None
    if density.isdigit() and 1 <= int(density) <= levels:
        return int(density) - 1
    raise RigbenchError(f"--density {density!r}: expected auto or a level 1..{levels}")


def level_range(model, level: int) -> tuple[int, int | None]:
    """Joint counts (lo, hi) of density ``level`` (0-based) from the model's learned edges:
    level 0 is [e_0, c_1], level k > 0 is (c_k, c_{k+1}]; the last level has no cap."""
    e = model.density.edges().detach().cpu().tolist()
    lo = 1 if level == 0 else int(np.floor(e[level])) + 1
    hi = None if level == len(e) - 2 else max(lo, int(np.floor(e[level + 1])))
    return lo, hi


def _main_bone_source(main_bones: str | Path | None) -> Callable[[dict], Skeleton | None]:
    if main_bones is None or str(main_bones) == "gt":
        return lambda row: None
    path = Path(main_bones)
    if not path.exists():
        raise RigbenchError(f"--main-bones {path}: no such file or folder")

    def read(p: Path) -> Skeleton:
        try:
            obj = json.loads(p.read_text())
            joints = np.asarray(obj["joints"], np.float64).reshape(-1, 3)
            parents = np.asarray(obj["parents"], np.int64)
            return Skeleton.from_parents(joints, parents, [f"main{k}" for k in range(len(joints))])
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise RigbenchError(f"{p}: not a main-bone JSON {{'joints', 'parents'}} ({err})") from err

    if path.is_file():
        one = read(path)
        return lambda row: one

    def per_asset(row: dict) -> Skeleton:
        p = path / f"{row['asset_id']}.json"
        if not p.is_file():
            raise RigbenchError(f"--main-bones {path}: no {p.name} for asset {row['asset_id']}")
        return read(p)

    return per_asset


def _prompt(tok, row: dict, main_bones: str | Path | None, source) -> np.ndarray:
    bos = np.array([tok.vocab.bos], dtype=np.int64)
    if main_bones is None:
        return bos
    if not isinstance(tok, JointPairTokenizer) or not tok.grouped:
        raise RigbenchError(f"--main-bones needs a grouped scheme (semantic...); the run uses {tok.name!r}")
    if str(main_bones) == "gt":
        labels, _ = skeleton_groups(row)
        sk = Skeleton(np.asarray(row["joints"], np.float64), np.asarray(row["parents"], np.int32),
                      tuple(row["names"]))
        return tok.encode_prefix(sk, labels, row["category"])
    return tok.encode_prefix(source(row))


def _chunks(rows: Iterable[dict], n: int) -> Iterable[list[dict]]:
    buf: list[dict] = []
    for r in rows:
        buf.append(r)
        if len(buf) == n:
            yield buf
            buf = []
    if buf:
        yield buf


def predict(run: str | Path, data: str | Path, out: str | Path, *, split: str = "test", density: str = "auto",
            cls: str = "auto", main_bones: str | Path | None = None, batch_size: int = 8, greedy: bool = False,
            temperature: float = 1.0, top_p: float = 0.95, max_new_tokens: int | None = None, seed: int = 0,
            limit: int | None = None, device: str | None = None, constrain_density: bool = False,
            overwrite: bool = False, progress: Callable[[int], None] | None = None) -> PredictSummary:
    """Generate a skeleton for each asset of ``split`` (module doc); returns counts."""
    dev = device or ("cuda" if torch.cuda.is_available() else "cpu")
    model, meta = load_run(run, map_location=dev)
    files = split_files(data, split)  # refuses a stale split; then the run's own dataset at another generation
    check_run_data(run, meta, data)
    model.eval()
    c = model.config
    tok = get_tokenizer(meta["tokenizer"]["name"], bins=meta["tokenizer"]["bins"])
    grammar = JointGrammar(tok) if isinstance(tok, JointPairTokenizer) else None
    level, klass = resolve_density(density, c.n_density), resolve_cls(cls)
    source = _main_bone_source(main_bones)
    out = Path(out)
    prepare_predictions_dir(out, overwrite)
    gen = torch.Generator(device=dev).manual_seed(seed)
    written, failed, joints_total, seen = 0, [], 0, 0
    rows = iter_rows(files)
    for chunk in _chunks(rows, batch_size):
        if limit is not None:
            chunk = chunk[: max(0, limit - seen)]
            if not chunk:
                break
        seen += len(chunk)
        prompts = [_prompt(tok, r, main_bones, source) for r in chunk]
        # Rows sharing a prompt length generate as one batch (the cache has no per-row offsets).
        by_len: dict[int, list[int]] = {}
        for i, p in enumerate(prompts):
            by_len.setdefault(len(p), []).append(i)
        for idxs in by_len.values():
            pts, nrm = [], []
            for i in idxs:
                r = chunk[i]
                pick = np.random.default_rng([seed, 7]).permutation(len(r["points"]))[: c.n_points]
                pts.append(r["points"][pick])
                nrm.append(r["normals"][pick])
            B = len(idxs)
            with torch.no_grad():
                cond, aux = model.condition(
                    torch.from_numpy(np.stack(pts)).to(dev), torch.from_numpy(np.stack(nrm)).to(dev),
                    None if klass is None else torch.full((B,), klass, device=dev),
                    None, None if level is None else torch.full((B,), level, device=dev))
            prompt = torch.from_numpy(np.stack([prompts[i] for i in idxs])).to(dev)
            budget = max_new_tokens or c.block_size - prompt.shape[1]
            ranges = None
            if constrain_density:
                levels = aux[:, c.n_cls:].argmax(-1) if level is None else torch.full((B,), level)
                ranges = [level_range(model, int(k)) for k in levels.tolist()]
            outs = generate(model, cond, prompt, budget, grammar=grammar, greedy=greedy, temperature=temperature,
                            top_p=top_p, generator=gen, eos_id=tok.vocab.eos, joint_ranges=ranges)
            for i, ids in zip(idxs, outs):
                aid = chunk[i]["asset_id"]
                try:
                    if len(prompts[i]) > 1:
                        res = tok.continue_from_prefix(prompts[i], ids)
                    else:
                        res = tok.decode(np.concatenate([prompts[i], ids]))
                except RigbenchError as err:
                    failed.append({"asset_id": aid, "reason": err.code, "detail": str(err)})
                    continue
                sk = res.skeleton
                names = [f"group{s}_joint{k}" for k, s in enumerate(res.segments.tolist())]
                obj = {"joints": sk.joints.round(7).tolist(), "parents": sk.parents.tolist(), "names": names}
                (out / f"{aid}.json").write_text(json.dumps(obj))
                written += 1
                joints_total += sk.n_joints
        if progress is not None:
            progress(len(chunk))
    (out / FAILURES).write_text("".join(json.dumps(f) + "\n" for f in failed))
    return PredictSummary(written, len(failed), joints_total / max(1, written), out)
