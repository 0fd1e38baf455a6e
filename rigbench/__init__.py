"""rigbench: rigged-asset curation, skeleton tokenization and a pinned skeleton benchmark."""

from .curation.loaders import load, loaders
from .curation.writers import save
from .errors import RigbenchError
from .skeleton import Normalization, RiggedAsset, Skeleton, SkinWeights

__all__ = [
    "Normalization",
    "RigbenchError",
    "RiggedAsset",
    "Skeleton",
    "SkinWeights",
    "load",
    "loaders",
    "save",
]
__version__ = "0.1.0"
