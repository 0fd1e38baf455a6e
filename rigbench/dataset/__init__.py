"""The dataset on disk: shards, manifest, index, split and token shard files, locks.

Every stage that reads or writes a curated dataset folder does it through
this package: ``open_dataset(OUT)`` to read one, ``shards`` to write shard
sets and their ``index.json`` (written last), ``rows`` to build shard rows,
``bins`` for the joint-count bins. Depends only on the core.
"""

from .reader import Dataset, dataset_lock, open_dataset, split_files

__all__ = ["Dataset", "dataset_lock", "open_dataset", "split_files"]
