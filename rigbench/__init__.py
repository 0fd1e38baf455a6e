"""rigbench: rigged-asset curation, skeleton tokenization and a pinned skeleton benchmark."""

from .errors import RigbenchError
from .formats.reading import load, loaders
from .formats.writing import save
from .skeleton import Normalization, RiggedAsset, Skeleton, SkinWeights
from .version import __version__  # noqa: F401  (rigbench.__version__)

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
