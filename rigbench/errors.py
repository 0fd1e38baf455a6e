"""One error tree for rigbench.

Every error a user can cause (a bad file, a bad flag) is a ``RigbenchError``;
the CLI turns it into one line on stderr and exit code 1. ``code`` is a
machine-readable reason that batch commands write to their manifests.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "CorruptFileError",
    "CyclicHierarchyError",
    "DegenerateMeshError",
    "EmptyAssetError",
    "InvalidSkeletonError",
    "LoadError",
    "MalformedSequenceError",
    "NonFiniteError",
    "RigbenchError",
    "SequenceTooLongError",
    "SplitError",
    "TokenizationError",
    "UnsupportedFeatureError",
    "UnsupportedFormatError",
    "WriteError",
]


class RigbenchError(Exception):
    """Root of every error rigbench raises on purpose."""

    code = "error"


class LoadError(RigbenchError):
    """A file could not be turned into a ``RiggedAsset``.

    The message always starts with the file's path so that one line names
    the file and the reason.
    """

    code = "load_error"

    def __init__(self, path: str | Path | None, reason: str) -> None:
        self.path = None if path is None else str(path)
        self.reason = reason
        super().__init__(reason if path is None else f"{path}: {reason}")


class UnsupportedFormatError(LoadError):
    """Unknown extension, or content that is not the format its name says."""

    code = "unsupported_format"


class CorruptFileError(LoadError):
    """Truncated, garbled or internally inconsistent file."""

    code = "corrupt_file"


class UnsupportedFeatureError(LoadError):
    """A valid file that needs something rigbench cannot decode (Draco, meshopt)."""

    code = "unsupported_feature"


class EmptyAssetError(LoadError):
    """A readable file with no skeleton in it."""

    code = "no_skeleton"


class InvalidSkeletonError(LoadError):
    """A skeleton that breaks the record's invariants."""

    code = "invalid_skeleton"


class CyclicHierarchyError(InvalidSkeletonError):
    code = "cyclic_hierarchy"


class NonFiniteError(InvalidSkeletonError):
    code = "non_finite"


class WriteError(RigbenchError):
    """A file could not be written (missing or read-only directory, bad pose, disk full).

    The message starts with the target path, as ``LoadError``'s does.
    """

    code = "write_error"

    def __init__(self, path: str | Path | None, reason: str) -> None:
        self.path = None if path is None else str(path)
        self.reason = reason
        super().__init__(reason if path is None else f"{path}: {reason}")


class TokenizationError(RigbenchError):
    """A skeleton or label set that a tokenizer cannot encode (unknown label, out-of-range joint)."""

    code = "tokenization_error"


class SequenceTooLongError(TokenizationError):
    """A skeleton with more joints than the scheme can index (parent-index: bins - 1)."""

    code = "sequence_too_long"


class MalformedSequenceError(TokenizationError):
    """A token sequence that is not a sentence of the scheme (bad length, unknown or misplaced ids)."""

    code = "malformed_sequence"


class SplitError(RigbenchError):
    """A split that cannot be made: bad --test/--val/--bins/--by, a missing or half-written dataset."""

    code = "split_error"


class DegenerateMeshError(RigbenchError):
    """A mesh with no triangle area to sample (no faces, or all of zero area)."""

    code = "degenerate_mesh"
