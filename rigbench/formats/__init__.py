"""File formats: one reader and one writer per format, behind one loader table.

``load(path)`` reads any supported file into ``RiggedAsset``s in the
canonical frame (Y up, metres, world-space bind pose); ``save(asset, path)``
writes one. Each format lives in its own subpackage (``fbx``, ``gltf``,
``usd``) or module (``rignet``) and is imported only when a file of that
format is read or written. This floor depends only on the core
(``skeleton``, ``errors``, ``constants``, ``schema``).
"""

from .reading import asset_id_of, load, loader_module, loaders
from .writing import save, writers

__all__ = ["asset_id_of", "load", "loader_module", "loaders", "save", "writers"]
