"""Archives as inputs: members of ``.zip``, ``.tar``/``.tar.gz``/``.tgz`` and ``.7z`` files, read in memory.

A member is named ``<archive path>!/<inner path>`` (``packs/robots.zip!/bot/bot.fbx``)
everywhere rigbench names a file; nothing is extracted to disk. Members
that could do harm if extracted or that cannot be read honestly are listed
with a reason instead: absolute or ``..`` paths (``unsafe_member_path``),
absurd compression ratios or sizes (``archive_bomb``), encrypted members
(``encrypted_member``); an archive that cannot be opened is one
``corrupt_archive``.

Pure stdlib (zipfile, tarfile) plus py7zr for ``.7z``, imported on use.
"""

from __future__ import annotations

import tarfile
import zipfile
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ..constants import TOL
from ..errors import CorruptFileError, LoadError, UnsupportedFeatureError

__all__ = ["ARCHIVE_SUFFIXES", "SEP", "Member", "is_archive", "list_members", "member_heads", "read_member",
           "sibling_bytes", "split_member"]

SEP = "!/"
ARCHIVE_SUFFIXES = (".zip", ".tar", ".tar.gz", ".tgz", ".7z")
# A member that expands more than this many times its compressed size is a
# zip bomb, not a model (real meshes compress 2-10x; a bomb 1000x and more).
MAX_RATIO = 200
# Below this size the ratio is not checked (a run of zeros compresses well).
_RATIO_FLOOR = 1 << 20


@dataclass(frozen=True)
class Member:
    """One archive entry: ``name`` (POSIX, inside the archive), ``size`` (declared bytes).

    problem: (reason code, detail) when it must not be read, else None.
    """

    name: str
    size: int
    problem: tuple[str, str] | None = None


def is_archive(name: str) -> bool:
    """True when ``name`` ends with an archive suffix rigbench opens (.usdz is USD, not an archive)."""
    return name.lower().endswith(ARCHIVE_SUFFIXES)


def split_member(path: str | Path) -> tuple[Path, str] | None:
    """(archive file, inner name) for ``archive!/inner``, or None for a plain path.

    The first ``!/`` whose left side is an archive name splits it; a real
    file or folder whose name holds ``!/`` is left alone.
    """
    text = str(path)
    start = 0
    while (k := text.find(SEP, start)) >= 0:
        outer = text[:k]
        if is_archive(outer) and not Path(text).exists():
            return Path(outer), text[k + len(SEP):]
        start = k + 1
    return None


def _unsafe(name: str) -> str | None:
    """Why ``name`` must not be trusted as a path inside the archive, or None."""
    if "\\" in name or name.startswith("/") or (len(name) > 1 and name[1] == ":"):
        return f"member {name!r} has an absolute or Windows path"
    if ".." in PurePosixPath(name).parts:
        return f"member {name!r} climbs out of the archive (..)"
    return None


def _check(name: str, size: int, packed: int | None, encrypted: bool) -> tuple[str, str] | None:
    why = _unsafe(name)
    if why:
        return "unsafe_member_path", why
    if encrypted:
        return "encrypted_member", f"member {name!r} is encrypted"
    if size > TOL.max_file_bytes:
        return "archive_bomb", f"member {name!r} declares {size} bytes, over the {TOL.max_file_bytes}-byte limit"
    if packed is not None and size > _RATIO_FLOOR and size > MAX_RATIO * max(packed, 1):
        return "archive_bomb", f"member {name!r} expands {size / max(packed, 1):.0f}x ({packed} -> {size} bytes)"
    return None


def _line(err: BaseException) -> str:
    """``Type: message`` on one line, shortened (tarfile lists one line per method it tried)."""
    return " ".join(f"{type(err).__name__}: {err}".split())[:300]


def _kind(path: Path) -> str:
    lower = path.name.lower()
    if lower.endswith(".zip"):
        return "zip"
    if lower.endswith(".7z"):
        return "7z"
    return "tar"


def list_members(path: Path) -> list[Member]:
    """Every regular-file member of the archive at ``path``, sorted by name.

    Raises ``CorruptFileError`` (not an archive, truncated) or
    ``UnsupportedFeatureError`` (no 7z reader), each naming ``path``.
    """
    try:
        kind = _kind(path)
        if kind == "zip":
            with zipfile.ZipFile(path) as zf:
                out = [Member(i.filename, i.file_size, _check(i.filename, i.file_size, i.compress_size,
                                                              bool(i.flag_bits & 0x1)))
                       for i in zf.infolist() if not i.is_dir()]
        elif kind == "7z":
            out = _list_7z(path)
        else:
            out = _list_tar(path)
    except LoadError as err:
        raise type(err)(path, err.reason) from err
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError, ValueError) as err:
        raise CorruptFileError(path, f"cannot open archive: {_line(err)}") from err
    return sorted(out, key=lambda m: m.name)


def _list_tar(path: Path) -> list[Member]:
    out, total = [], 0
    budget = max(MAX_RATIO * path.stat().st_size, TOL.max_file_bytes)
    with tarfile.open(path, "r:*") as tf:
        for info in tf:  # streams: a bomb is stopped before it is all decompressed
            if not info.isfile():
                if info.issym() or info.islnk():
                    out.append(Member(info.name, 0, ("unsafe_member_path", f"member {info.name!r} is a link")))
                continue
            total += info.size
            if total > budget:
                raise CorruptFileError(None, f"archive expands past {budget} bytes ({MAX_RATIO}x its size): "
                                             "an archive bomb")
            out.append(Member(info.name, info.size, _check(info.name, info.size, None, False)))
    return out


def _py7zr():
    try:
        import py7zr
    except ImportError as err:
        raise UnsupportedFeatureError(None, "a .7z archive and py7zr is not installed") from err
    return py7zr


def _list_7z(path: Path) -> list[Member]:
    py7zr = _py7zr()
    try:
        with py7zr.SevenZipFile(path) as z:
            encrypted = z.needs_password()
            entries = [e for e in z.list() if not e.is_directory]
    except py7zr.exceptions.PasswordRequired:
        encrypted, entries = True, []
    except (py7zr.exceptions.Bad7zFile, py7zr.exceptions.ArchiveError) as err:
        raise CorruptFileError(None, f"cannot open archive: {_line(err)}") from err
    if encrypted and not entries:
        return [Member(path.name, 0, ("encrypted_member", "the 7z archive's headers are encrypted"))]
    # 7z compresses members as one solid block: judge the ratio of the whole.
    packed = path.stat().st_size
    whole = sum(e.uncompressed for e in entries)
    out = []
    for e in entries:
        problem = _check(e.filename, e.uncompressed, None, encrypted)
        if problem is None and whole > _RATIO_FLOOR and whole > MAX_RATIO * packed:
            problem = ("archive_bomb", f"the archive expands {whole / packed:.0f}x ({packed} -> {whole} bytes)")
        out.append(Member(e.filename, e.uncompressed, problem))
    return out


def member_heads(path: Path, names: list[str], n: int = 4096) -> dict[str, bytes]:
    """The first ``n`` bytes of each named member (one pass; members that fail to read are left out).

    For ``.7z`` (solid blocks: reading a head means decoding the block) no
    heads are read and the caller goes by the names.
    """
    wanted, out = set(names), {}
    kind = _kind(path)
    try:
        if kind == "zip":
            with zipfile.ZipFile(path) as zf:
                for name in names:
                    try:
                        with zf.open(name) as fh:
                            out[name] = fh.read(n)
                    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, ValueError):
                        continue
        elif kind == "tar":
            with tarfile.open(path, "r:*") as tf:
                for info in tf:
                    if info.name in wanted and info.isfile():
                        fh = tf.extractfile(info)
                        out[info.name] = fh.read(n) if fh is not None else b""
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError, ValueError):
        pass  # read_member gives the reason when the member is loaded
    return out


def read_member(path: Path, name: str) -> bytes:
    """The bytes of member ``name`` of the archive at ``path`` (never more than the size limit).

    Raises a ``LoadError`` naming ``path!/name``: missing member, unsafe
    path, encryption, bomb, truncated or corrupt data.
    """
    label = Path(f"{path}{SEP}{name}")
    if _kind(path) == "tar":
        return _tar_member(path, name, label)
    try:
        members = {m.name: m for m in list_members(path)}
    except LoadError as err:
        raise type(err)(label, err.reason) from err
    member = members.get(name)
    if member is None:
        raise LoadError(label, "no such member in the archive")
    if member.problem is not None:
        raise CorruptFileError(label, member.problem[1])
    limit = TOL.max_file_bytes
    try:
        kind = _kind(path)
        if kind == "zip":
            with zipfile.ZipFile(path) as zf, zf.open(name) as fh:
                data = fh.read(limit + 1)
        elif kind == "7z":
            py7zr = _py7zr()
            factory = py7zr.io.BytesIOFactory(limit + 1)
            with py7zr.SevenZipFile(path) as z:
                z.extract(targets=[name], factory=factory)
            data = factory.products[name].read()
        else:
            with tarfile.open(path, "r:*") as tf:
                fh = tf.extractfile(name)
                data = fh.read(limit + 1) if fh is not None else b""
    except LoadError:
        raise
    except (zipfile.BadZipFile, tarfile.TarError, EOFError, OSError, ValueError, KeyError, RuntimeError) as err:
        # RuntimeError: zipfile's "password required"; BadZipFile: a CRC mismatch.
        raise CorruptFileError(label, f"cannot read the member: {_line(err)}") from err
    except Exception as err:  # py7zr's own errors for broken streams
        raise CorruptFileError(label, f"cannot read the member: {_line(err)}") from err
    if len(data) > limit:
        raise CorruptFileError(label, f"member expands past the {limit}-byte limit")
    return data


# The members of the last tar read, so that curating a .tar.gz (no random
# access: every read decompresses from the start) costs one pass, not one per member.
_TAR_CACHE: dict[str, object] = {"key": None, "members": {}}
_TAR_CACHE_BYTES = 512 << 20


def _tar_member(path: Path, name: str, label: Path) -> bytes:
    """Member ``name`` of a tar, from one streaming pass that keeps the archive's members when they fit."""
    try:
        st = path.stat()
    except OSError as err:
        raise LoadError(label, f"cannot read the archive: {err.strerror or err}") from err
    key = (str(path), st.st_size, st.st_mtime_ns)
    if _TAR_CACHE["key"] != key:
        members: dict[str, bytes | tuple[str, str]] = {}
        kept, total, complete = 0, 0, True
        budget = max(MAX_RATIO * st.st_size, TOL.max_file_bytes)
        try:
            with tarfile.open(path, "r:*") as tf:
                for info in tf:
                    if not info.isfile():
                        if info.issym() or info.islnk():
                            members[info.name] = ("unsafe_member_path", f"member {info.name!r} is a link")
                        continue
                    total += info.size
                    if total > budget:
                        raise CorruptFileError(label, f"archive expands past {budget} bytes: an archive bomb")
                    problem = _check(info.name, info.size, None, False)
                    if problem is not None:
                        members[info.name] = problem
                    elif info.name == name or kept + info.size <= _TAR_CACHE_BYTES:
                        fh = tf.extractfile(info)
                        members[info.name] = fh.read(info.size) if fh is not None else b""
                        kept += info.size
                    else:
                        complete = False
        except (tarfile.TarError, EOFError, OSError, ValueError) as err:
            raise CorruptFileError(label, f"cannot open archive: {_line(err)}") from err
        if not complete or kept > _TAR_CACHE_BYTES:
            return _pick(members, name, label)  # too big to keep: this member only
        _TAR_CACHE.update(key=key, members=members)
    return _pick(_TAR_CACHE["members"], name, label)


def _pick(members: dict, name: str, label: Path) -> bytes:
    got = members.get(name)
    if got is None:
        raise LoadError(label, "no such member in the archive")
    if isinstance(got, tuple):
        raise CorruptFileError(label, got[1])
    return got


def sibling_bytes(path: Path, relative: str) -> bytes:
    """Bytes of ``relative`` next to ``path``: inside the same archive when ``path`` is a member.

    Raises ``FileNotFoundError``/``OSError`` like reading a file would
    (a member that is missing or unsafe reads as not found).
    """
    split = split_member(path)
    if split is None:
        return (path.parent / relative).read_bytes()
    archive, inner = split
    target = PurePosixPath(inner).parent / relative
    parts: list[str] = []
    for part in target.parts:  # resolve "a/../b" inside the archive, never above its root
        if part == "..":
            if not parts:
                raise FileNotFoundError(f"{relative} climbs out of the archive")
            parts.pop()
        elif part != ".":
            parts.append(part)
    try:
        return read_member(archive, "/".join(parts))
    except LoadError as err:
        raise FileNotFoundError(err.reason) from err
