"""Discovery: walk a raw folder and decide what each file is.

Every file under the raw root ends up either as an ``Input`` (something a
loader should try) or as a ``Skipped`` entry with a status and a reason
(``not_an_asset`` for textures, documents, companions of a RigNet pair;
``failed`` for broken symlinks and unreadable files; ``rejected`` for an
archive that cannot be opened and for unsafe, encrypted or bomb members),
so the manifest can list every file and nothing is silently ignored.

Archives (``.zip``, ``.tar``, ``.tar.gz``, ``.tgz``, ``.7z``) are opened in
memory and their members discovered like files, named
``archive.zip!/inner/path`` (formats/archive.py); other compressed files
(``.rar``, a lone ``.gz``) are listed as ``archive`` and not unpacked.

Formats come from the extension *and* the first bytes: a file whose content
is a known asset format different from its name (a GLB named ``.fbx``) is
tried by its content and the decision is noted; a file named like an asset
whose content is unrecognized is still handed to its loader, which rejects
it with its own clear reason.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import LoadError
from ..formats.archive import SEP, is_archive, list_members, member_heads
from ..formats.reading import loaders, unreadable_kind

__all__ = ["Discovery", "Input", "Skipped", "discover", "discover_archive", "sniff"]

_HEAD_BYTES = 4096
RIG_SUFFIX = "_rig.txt"

# Extensions of files that commonly sit next to assets: each gets its own
# reason so the manifest says what was there.
_KINDS = {
    "texture": {".png", ".jpg", ".jpeg", ".tga", ".bmp", ".tif", ".tiff", ".exr", ".hdr", ".dds", ".ktx",
                ".ktx2", ".webp", ".psd", ".gif"},
    "archive": {".zip", ".tar", ".gz", ".tgz", ".bz2", ".xz", ".7z", ".rar", ".zst"},
    "buffer": {".bin"},
    "material": {".mtl"},
    "data": {".parquet", ".arrow", ".npz", ".npy", ".pkl", ".h5", ".hdf5"},
    "document": {".md", ".txt", ".json", ".jsonl", ".pdf", ".html", ".htm", ".csv", ".xml", ".yaml", ".yml",
                 ".rst", ".log"},
}


@dataclass(frozen=True)
class Input:
    """One thing to load: ``path`` (POSIX, relative to the raw root) names it.

    format: the loader format to use (by content when it disagrees with the name)
    by_content: True when ``format`` comes from the bytes, not the extension
    companions: other files that are part of this input (a RigNet ``_rig.txt``)
    note: one line saying what discovery decided, or None
    """

    path: str
    abspath: str
    format: str
    by_content: bool = False
    companions: tuple[str, ...] = ()
    note: str | None = None


@dataclass(frozen=True)
class Skipped:
    """A file (or directory entry) that is not loaded, with why."""

    path: str
    status: str  # "not_an_asset" | "failed" | "rejected" (a bad archive or member, an unreadable format)
    reason: str
    detail: str
    format: str | None = None  # the kind of a known format rigbench cannot read (reason unsupported_format)


@dataclass
class Discovery:
    inputs: list[Input] = field(default_factory=list)
    skipped: list[Skipped] = field(default_factory=list)


def sniff(head: bytes, name: str) -> tuple[str | None, str | None]:
    """(asset format, other kind) guessed from a file's first bytes.

    Returns ("gltf" | "fbx" | "usd" | "blend" | "mmd" | "collada", None) for recognized asset content,
    (None, "texture" | "archive") for recognized non-asset content, else
    (None, None). ``name`` disambiguates zip (USDZ vs archive).
    """
    lower = name.lower()
    if head.startswith(b"glTF"):
        return "gltf", None
    if head.startswith(b"Kaydara FBX Binary"):
        return "fbx", None
    if head.startswith(b"PXR-USDC") or head.startswith(b"#usda"):
        return "usd", None
    if head.startswith(b"BLENDER"):
        return "blend", None
    if head.startswith((b"PMX ", b"Pmd")):
        return "mmd", None
    if head.startswith(b"PK\x03\x04"):
        return ("usd", None) if lower.endswith(".usdz") else (None, "archive")
    text = head.lstrip(b"\xef\xbb\xbf \t\r\n")
    if text.startswith(b"; FBX") or b"FBXHeaderExtension" in head:
        return "fbx", None
    if text.startswith(b"{") and b'"asset"' in head and lower.endswith((".gltf", ".vrm", ".glb", ".fbx")):
        return "gltf", None
    if text.startswith(b"<") and b"<COLLADA" in head:
        return "collada", None
    if head.startswith((b"\x89PNG", b"\xff\xd8\xff", b"GIF8", b"DDS ", b"\xabKTX")):
        return None, "texture"
    if head.startswith((b"\x1f\x8b", b"7z\xbc\xaf", b"Rar!", b"BZh", b"\xfd7zXZ", b"(\xb5/\xfd")) or (
        len(head) > 262 and head[257:262] == b"ustar"
    ):
        return None, "archive"
    return None, None


def _ext_format(name: str, table: dict[str, str]) -> str | None:
    lower = name.lower()
    for suffix in sorted(table, key=len, reverse=True):
        if lower.endswith(suffix):
            return table[suffix]
    return None


def _kind_by_ext(name: str) -> str:
    suffix = Path(name).suffix.lower()
    for kind, exts in _KINDS.items():
        if suffix in exts:
            return kind
    return "unknown_type"


def _walk(root: Path, exclude: set[tuple[int, int]], out: Discovery) -> list[tuple[str, Path]]:
    """Every regular file under ``root`` as (relative POSIX path, path), sorted.

    Directory symlinks are followed once: a link back to a directory already
    being walked (a loop) or already walked (an alias) is recorded, not
    followed again, so the walk always ends.
    """
    files: list[tuple[str, Path]] = []
    root_st = root.stat()
    visited: set[tuple[int, int]] = set()
    # Real directories are walked before symlinked ones, so a folder reachable
    # both ways is listed under its real path and the link is the duplicate.
    real: list[tuple[Path, str, tuple[tuple[int, int], ...]]] = [(root, "", ((root_st.st_dev, root_st.st_ino),))]
    links: list[tuple[Path, str, tuple[tuple[int, int], ...]]] = []
    while real or links:
        directory, rel_dir, ancestors = real.pop() if real else links.pop(0)
        if ancestors[-1] in visited:
            out.skipped.append(Skipped(rel_dir, "not_an_asset", "duplicate_directory",
                                       "directory already walked under another name; not followed"))
            continue
        visited.add(ancestors[-1])
        try:
            entries = sorted(os.scandir(directory), key=lambda e: e.name)
        except OSError as err:
            out.skipped.append(Skipped(rel_dir or ".", "failed", "unreadable",
                                       f"cannot list directory: {err.strerror or err}"))
            continue
        subdirs = []
        for entry in entries:
            rel = f"{rel_dir}/{entry.name}" if rel_dir else entry.name
            path = Path(entry.path)
            try:
                st = path.stat()  # follows symlinks
            except OSError as err:
                if entry.is_symlink():
                    reason, detail = "broken_symlink", f"symlink to {os.readlink(path)!s} does not resolve"
                    if err.errno == 40:  # ELOOP: a symlink chain that points at itself
                        reason, detail = "symlink_loop", "symlink chain loops back on itself"
                    out.skipped.append(Skipped(rel, "failed", reason, detail))
                else:
                    out.skipped.append(Skipped(rel, "failed", "unreadable", f"cannot stat: {err.strerror or err}"))
                continue
            if stat.S_ISDIR(st.st_mode):
                key = (st.st_dev, st.st_ino)
                if key in exclude:
                    continue  # the output folder inside the raw folder
                if key in ancestors:
                    out.skipped.append(Skipped(rel, "not_an_asset", "symlink_loop",
                                               "directory symlink points back to one of its parents; not followed"))
                elif entry.is_symlink():
                    links.append((path, rel, (*ancestors, key)))
                else:
                    subdirs.append((path, rel, (*ancestors, key)))
            elif stat.S_ISREG(st.st_mode):
                files.append((rel, path))
            else:
                out.skipped.append(Skipped(rel, "not_an_asset", "special_file", "not a regular file"))
        real.extend(reversed(subdirs))
    files.sort()
    return files


def _archive_entries(rel: str, path: Path, out: Discovery) -> list[tuple[str, str, bytes]]:
    """The members of archive ``path`` as (rel, path to open, first bytes); problems go to ``out.skipped``.

    An archive that cannot be opened is one ``rejected`` entry; each unsafe,
    encrypted or bomb member is one ``rejected`` entry of its own.
    """
    try:
        members = list_members(path)
    except LoadError as err:
        out.skipped.append(Skipped(rel, "rejected", "corrupt_archive", err.reason))
        return []
    if not members:
        out.skipped.append(Skipped(rel, "not_an_asset", "archive", "archive with no files"))
        return []
    good = []
    for m in members:
        inner = f"{rel}{SEP}{m.name}"
        if m.problem is not None:
            out.skipped.append(Skipped(inner, "rejected", m.problem[0], m.problem[1]))
        else:
            good.append(m.name)
    heads = member_heads(path, good, _HEAD_BYTES)
    return [(f"{rel}{SEP}{name}", f"{path}{SEP}{name}", heads.get(name, b"")) for name in good]


def _classify(rel: str, abspath: str, head: bytes, by_rel: set[str], table: dict[str, str], out: Discovery) -> None:
    """Add file ``rel`` to ``out`` as an input or a skipped entry, by its name and first bytes."""
    name = rel.rsplit("/", 1)[-1]
    ext_fmt = _ext_format(name, table)
    content_fmt, other = sniff(head, name)
    if ext_fmt == "rignet":
        if rel.lower().endswith(RIG_SUFFIX):
            obj = rel[: -len(RIG_SUFFIX)] + ".obj"
            if obj in by_rel:
                out.skipped.append(Skipped(rel, "not_an_asset", "companion", f"rig file of the RigNet pair {obj}"))
                return
            out.inputs.append(Input(rel, abspath, "rignet", note="rig file without an OBJ mesh"))
        else:
            rig = rel[: -len(Path(name).suffix)] + RIG_SUFFIX
            out.inputs.append(Input(rel, abspath, "rignet", companions=(rig,) if rig in by_rel else ()))
        return
    if content_fmt is not None and content_fmt != ext_fmt:
        named = f"named {Path(name).suffix or 'without extension'}"
        out.inputs.append(Input(rel, abspath, content_fmt, by_content=True,
                                note=f"{named} but its content is {content_fmt}: loaded as {content_fmt}"))
    elif ext_fmt is not None:
        out.inputs.append(Input(rel, abspath, ext_fmt))
    elif (known := unreadable_kind(name)) is not None:
        out.skipped.append(Skipped(rel, "rejected", "unsupported_format",
                                   f"{known[1]}: a known format rigbench cannot read", format=known[0]))
    else:
        kind = other or _kind_by_ext(name)
        if kind == "archive" and SEP in rel:
            out.skipped.append(Skipped(rel, "not_an_asset", "archive", "archive inside an archive (not unpacked)"))
            return
        detail = {"texture": "image file", "archive": "archive (not unpacked)", "buffer": "binary buffer",
                  "material": "material library", "data": "data file", "document": "text or document file"}.get(
            kind, f"not a supported asset type ({Path(name).suffix or 'no extension'})")
        out.skipped.append(Skipped(rel, "not_an_asset", kind, detail))


def discover(raw: str | Path, *, exclude: list[Path] | tuple[Path, ...] = ()) -> Discovery:
    """Walk ``raw`` recursively and classify every file.

    ``exclude``: directories not to walk (the output folder when it lies
    inside ``raw``). Returns a ``Discovery`` with inputs and skipped entries,
    each sorted by path.
    """
    root = Path(raw)
    table = loaders()
    out = Discovery()
    excluded = set()
    for p in exclude:
        try:
            st = Path(p).stat()
            excluded.add((st.st_dev, st.st_ino))
        except OSError:
            pass
    files = _walk(root, excluded, out)
    entries: list[tuple[str, str, bytes]] = []  # (rel, path to open, first bytes)
    for rel, path in files:
        if is_archive(path.name):
            entries.extend(_archive_entries(rel, path, out))
            continue
        try:
            with open(path, "rb") as fh:
                head = fh.read(_HEAD_BYTES)
        except OSError as err:
            out.skipped.append(Skipped(rel, "failed", "unreadable", f"cannot read: {err.strerror or err}"))
            continue
        entries.append((rel, str(path), head))
    by_rel = {rel for rel, _, _ in entries}
    for rel, abspath, head in entries:
        _classify(rel, abspath, head, by_rel, table, out)
    out.inputs.sort(key=lambda i: i.path)
    out.skipped.sort(key=lambda s: s.path)
    return out


def discover_archive(path: str | Path) -> Discovery:
    """What ``discover`` would make of each member of the one archive ``path``.

    Entries are named ``<archive file name>!/<member>``; an archive that
    cannot be opened is one ``corrupt_archive`` entry named by the file.
    """
    path = Path(path)
    out = Discovery()
    entries = _archive_entries(path.name, path, out)
    by_rel = {rel for rel, _, _ in entries}
    table = loaders()
    for rel, abspath, head in entries:
        _classify(rel, abspath, head, by_rel, table, out)
    out.inputs.sort(key=lambda i: i.path)
    out.skipped.sort(key=lambda s: s.path)
    return out
