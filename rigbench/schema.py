"""The Arrow schemas of rigbench's files, declared once.

Writers, readers and tests import these; nothing else spells a column.

Shard rows (``OUT/shards/*.parquet``, or once split ``OUT/splits/{split}-*.parquet``) hold
coordinates in the **normalized frame** (mesh bbox centred, longest side 1:
the frame of models and metrics); ``center`` and ``scale`` map them back to
the canonical frame (Y up, metres): ``x_m = x * scale + center``.
"""

from __future__ import annotations

import pyarrow as pa

__all__ = [
    "ASSIGNMENT_SCHEMA",
    "MANIFEST_SCHEMA",
    "RESULTS_SCHEMA",
    "SCHEMA_VERSION",
    "SHARD_SCHEMA",
    "SPLIT_SCHEMA",
    "STATUSES",
    "SYNTH_MANIFEST_SCHEMA",
    "TOKEN_SCHEMA",
    "results_schema",
]

# 2: every row stored once (a split moves the rows into the split shards and the curated
# index.json says "rows_in": "splits"; a finished curation leaves no resume cache); shard
# encoding: statistics on the flat columns only, BYTE_STREAM_SPLIT points, zstd level 1.
# Columns and types are those of 1, and version-1 folders read as before.
SCHEMA_VERSION = 2

_XYZ32 = pa.list_(pa.float32(), 3)
_TRI32 = pa.list_(pa.int32(), 3)

SHARD_SCHEMA = pa.schema(
    [
        pa.field("asset_id", pa.string(), nullable=False),  # sha256 hex of the source bytes
        pa.field("source", pa.string(), nullable=False),  # path relative to the raw root
        pa.field("format", pa.string(), nullable=False),  # fbx | gltf | usd | rignet
        pa.field("category", pa.string(), nullable=False),  # humanoid | tetrapod | ... | other
        pa.field("category_confidence", pa.float32()),  # 1.0 when given by a mapping file
        pa.field("category_source", pa.string()),  # "mapping" | "inferred"
        pa.field("group_id", pa.string(), nullable=False),  # near-duplicate group
        pa.field("n_joints", pa.int32(), nullable=False),
        pa.field("joints", pa.list_(_XYZ32), nullable=False),  # (J, 3) normalized frame
        pa.field("parents", pa.list_(pa.int32()), nullable=False),  # (J,), -1 root, parents[k] < k
        pa.field("names", pa.list_(pa.string()), nullable=False),  # (J,)
        pa.field("labels", pa.list_(pa.string())),  # (J,) semantic class, null until labelled
        pa.field("groups", pa.list_(pa.string())),  # (J,) semantic group, null until labelled
        pa.field("vertices", pa.list_(_XYZ32), nullable=False),  # (V, 3) normalized frame
        pa.field("faces", pa.list_(_TRI32), nullable=False),  # (F, 3)
        pa.field("skin_vertex", pa.list_(pa.int32())),  # sparse skin: (N,) vertex index
        pa.field("skin_joint", pa.list_(pa.int32())),  # (N,) joint index
        pa.field("skin_weight", pa.list_(pa.float32())),  # (N,) weight
        pa.field("center", pa.list_(pa.float64(), 3), nullable=False),  # normalization
        pa.field("scale", pa.float64(), nullable=False),  # longest bbox side, metres
        pa.field("points", pa.list_(_XYZ32), nullable=False),  # (8192, 3) surface samples
        pa.field("normals", pa.list_(_XYZ32), nullable=False),  # (8192, 3) unit normals
        pa.field("n_trees", pa.int32(), nullable=False),
        pa.field("flags", pa.list_(pa.string())),  # reported, non-rejecting findings (codes)
        pa.field("warnings", pa.list_(pa.string())),  # loader decisions
    ],
    metadata={"rigbench_schema_version": str(SCHEMA_VERSION)},
)

# Split shards: the shard columns plus the split the row belongs to.
SPLIT_SCHEMA = SHARD_SCHEMA.append(pa.field("split", pa.string(), nullable=False))

# ``OUT/splits/split.parquet``: which split each accepted asset is in.
ASSIGNMENT_SCHEMA = pa.schema(
    [
        pa.field("asset_id", pa.string(), nullable=False),
        pa.field("split", pa.string(), nullable=False),  # train | val | test
        # the stratum the asset's group was drawn in (its home stratum), e.g. "humanoid/5-49";
        # small strata pooled: "bird/*", "*"; "all" without --stratify
        pa.field("stratum", pa.string(), nullable=False),
        pa.field("group_id", pa.string(), nullable=False),  # near-duplicate group (never straddles splits)
    ],
    metadata={"rigbench_schema_version": str(SCHEMA_VERSION)},
)

# What happened to each input file of a curation run.
STATUSES = ("accepted", "rejected", "duplicate", "failed", "not_an_asset")

MANIFEST_SCHEMA = pa.schema(
    [
        pa.field("path", pa.string(), nullable=False),  # relative to the raw root
        pa.field("asset_id", pa.string()),  # null when the file could not be read
        pa.field("format", pa.string()),
        pa.field("status", pa.string(), nullable=False),  # one of STATUSES
        pa.field("reason", pa.string()),  # machine-readable reason code
        pa.field("detail", pa.string()),  # one human line
        pa.field("category", pa.string()),
        pa.field("n_joints", pa.int32()),
        pa.field("n_vertices", pa.int32()),
        pa.field("group_id", pa.string()),
        pa.field("duplicate_of", pa.string()),  # path of the kept copy
        pa.field("load_s", pa.float64()),
        pa.field("total_s", pa.float64()),
    ],
    metadata={"rigbench_schema_version": str(SCHEMA_VERSION)},
)


# Per-asset scores of one method (``rigbench score --out``). The per-tau
# metrics add one float64 column per tau, named ``{metric}@{tau:g}`` (e.g.
# ``f1@0.01``), between ``detail`` and ``cd_j2j``: see ``results_schema``.
# Predicted skeletons are kept (normalized frame) so that leaderboards can
# render them. Metadata ``rigbench_results`` holds a JSON object: method,
# protocol, taus, split, frame, gt, predictions.
RESULTS_SCHEMA = pa.schema(
    [
        pa.field("asset_id", pa.string(), nullable=False),
        pa.field("category", pa.string(), nullable=False),
        pa.field("joint_bin", pa.string(), nullable=False),  # "5-49", "50-149", "150+" (split's labels)
        pa.field("format", pa.string(), nullable=False),
        pa.field("n_joints", pa.int32(), nullable=False),  # ground truth
        pa.field("n_pred_joints", pa.int32()),  # null on failure
        pa.field("ok", pa.bool_(), nullable=False),  # False: a failure, scored as one
        pa.field("failure", pa.string()),  # reason code, null when ok
        pa.field("detail", pa.string()),  # one human line
        pa.field("cd_j2j", pa.float64(), nullable=False),
        pa.field("cd_j2b", pa.float64(), nullable=False),
        pa.field("cd_b2b", pa.float64(), nullable=False),
        pa.field("pred_joints", pa.list_(_XYZ32)),  # (P, 3) normalized frame, null on failure
        pa.field("pred_parents", pa.list_(pa.int32())),  # (P,)
    ],
    metadata={"rigbench_schema_version": str(SCHEMA_VERSION)},
)


def results_schema(per_tau_metrics: tuple[str, ...], taus: tuple[float, ...]) -> pa.Schema:
    """RESULTS_SCHEMA with one ``{metric}@{tau:g}`` float64 column per metric and tau."""
    schema = RESULTS_SCHEMA
    at = schema.get_field_index("cd_j2j")
    for name in reversed([f"{m}@{t:g}" for m in per_tau_metrics for t in taus]):
        schema = schema.insert(at, pa.field(name, pa.float64(), nullable=False))
    return schema


# The sidecar of ``rigbench synth OUT``: one row per generated file, with the
# ground truth no file carries (category, per-joint labels, injected defect).
SYNTH_MANIFEST_SCHEMA = pa.schema(
    [
        pa.field("file", pa.string(), nullable=False),  # relative to OUT (the .obj of a RigNet pair)
        pa.field("asset_id", pa.string(), nullable=False),  # as rigbench.load computes it
        pa.field("name", pa.string(), nullable=False),
        pa.field("category", pa.string(), nullable=False),
        pa.field("format", pa.string(), nullable=False),  # loader format: gltf | fbx | usd | rignet
        pa.field("n_joints", pa.int32(), nullable=False),
        pa.field("n_vertices", pa.int32(), nullable=False),
        pa.field("n_faces", pa.int32(), nullable=False),
        pa.field("band", pa.string(), nullable=False),  # "5-49" | "50-149" | "150+" | "<5"
        pa.field("defect", pa.string()),  # injected defect, null when clean
        pa.field("expected_reason", pa.string()),  # the reason code curation must give, null: accept
        pa.field("posed", pa.bool_(), nullable=False),  # the file's current pose is not the bind pose
        pa.field("labels", pa.list_(pa.string()), nullable=False),  # (J,) semantic class per joint
    ],
    metadata={"rigbench_schema_version": str(SCHEMA_VERSION)},
)


# Token shards (``rigbench tokenize OUT --write``): ``OUT/tokens/<scheme>-<bins>/tokens-*.parquet``,
# one row per encodable asset; ids fit int16 (tokenizers cap bins at 32,000).
TOKEN_SCHEMA = pa.schema(
    [
        pa.field("asset_id", pa.string(), nullable=False),
        pa.field("split", pa.string()),  # train | val | test; null when read from the curated shards
        pa.field("category", pa.string(), nullable=False),
        pa.field("n_joints", pa.int32(), nullable=False),
        pa.field("n_tokens", pa.int32(), nullable=False),
        pa.field("tokens", pa.list_(pa.int16()), nullable=False),  # (T,) BOS ... EOS
    ],
    metadata={"rigbench_schema_version": str(SCHEMA_VERSION)},
)
