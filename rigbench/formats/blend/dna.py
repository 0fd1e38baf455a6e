"""The ``.blend`` container: header, blocks and the self-describing DNA (SDNA).

A .blend file is a header, then blocks (a 4-byte code, a length, the
address the data had in memory when saved, an SDNA struct index and a
count), ending with ``ENDB``. The ``DNA1`` block describes every struct:
field names (with ``*`` for pointers and ``[n]`` for arrays), type names
and sizes, so any version's structs can be read by name. Whole files may be
gzip- (before 3.0) or zstd-compressed (3.0 and later).

Both block-header layouts are read: the classic one (``BLENDER-v279``:
pointer size ``-``/``_``, endianness ``v``/``V``, three version digits) and
the large one of Blender 5 (``BLENDER17-01v0500``).
"""

from __future__ import annotations

import gzip
import re
import struct
import zlib
from bisect import bisect_right
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...errors import CorruptFileError, UnsupportedFeatureError, UnsupportedFormatError

__all__ = ["BlendFile", "Block", "Field", "decompress"]

_ARRAY = re.compile(r"\[(\d+)\]")


def decompress(data: bytes) -> bytes:
    """The raw .blend bytes of a plain, gzip- or zstd-compressed file."""
    if data.startswith(b"\x1f\x8b"):
        try:
            return gzip.decompress(data)
        except (OSError, EOFError, zlib.error) as err:
            raise CorruptFileError(None, f"bad gzip-compressed .blend: {err}") from err
    if data.startswith(b"\x28\xb5\x2f\xfd"):
        try:
            from backports import zstd
        except ImportError:
            try:
                from compression import zstd  # Python 3.14+
            except ImportError as err:
                raise UnsupportedFeatureError(None, "zstd-compressed .blend needs backports.zstd") from err
        try:
            return zstd.decompress(data)
        except zstd.ZstdError as err:
            raise CorruptFileError(None, f"bad zstd-compressed .blend: {err}") from err
    return data


@dataclass(frozen=True)
class Field:
    """One struct field: byte offset, type name, pointer flag, array dims, total size."""

    name: str
    offset: int
    type: str
    pointer: bool
    dims: tuple[int, ...]
    size: int


class Block(NamedTuple):
    """One file block: code, data offset and length in the file, old address, SDNA struct, count."""

    code: bytes
    offset: int
    length: int
    address: int
    sdna: int
    count: int


class _Structs(dict):
    """Struct name -> {field name: ``Field``}, each struct's fields worked out on first use.

    A file describes ~900 structs and ~5,000 field names; a rig needs a
    dozen of them, so the rest are never decoded.
    """

    def __init__(self, dna: BlendFile, index: dict[str, tuple[int, int]], shorts: list[int],
                 names: list[bytes]) -> None:
        super().__init__()
        self._dna, self._index, self._shorts, self._names = dna, index, shorts, names

    def __missing__(self, key: str) -> dict[str, Field]:
        if key not in self._index:
            raise KeyError(key)
        at, n = self._index[key]
        dna, fields, offset = self._dna, {}, 0
        for k in range(n):
            ft, fn = self._shorts[at + 2 * k], self._shorts[at + 2 * k + 1]
            if not (0 <= ft < len(dna.types) and 0 <= fn < len(self._names)):
                raise CorruptFileError(None, f"bad DNA1 block: struct {key!r} field {k} out of range")
            name = self._names[fn].decode("latin-1")
            pointer = name.startswith("*") or name.startswith("(*")
            dims = tuple(int(x) for x in _ARRAY.findall(name))
            count = 1
            for x in dims:
                count *= x
            size = (dna.ptr if pointer else dna.type_sizes[ft]) * count
            clean = name.lstrip("*(").split("[", 1)[0].split(")", 1)[0]
            fields[clean] = Field(clean, offset, dna.types[ft], pointer, dims, size)
            offset += size
        self[key] = fields
        return fields

    def get(self, key, default=None):
        return self[key] if key in self else default

    def __contains__(self, key) -> bool:
        return dict.__contains__(self, key) or key in self._index


class BlendFile:
    """A parsed .blend: blocks, structs by name and pointer resolution."""

    def __init__(self, raw: bytes) -> None:
        if not raw.startswith(b"BLENDER"):
            raise UnsupportedFormatError(None, "not a Blender file (no BLENDER header)")
        self.data = raw
        if raw[7:8] in (b"-", b"_"):
            self.ptr = 8 if raw[7:8] == b"-" else 4
            self.endian = "<" if raw[8:9] == b"v" else ">"
            self.version = _version(raw[9:12])
            head_fmt = f"{self.endian}4si{'Q' if self.ptr == 8 else 'I'}ii"
            at, order = 12, (0, 1, 2, 3, 4)
        elif raw[7:9].isdigit() and raw[9:10] == b"-":
            size, fmt_version = int(raw[7:9]), raw[10:12]
            if fmt_version != b"01" or raw[12:13] != b"v":
                raise UnsupportedFeatureError(None, f"Blender file format {fmt_version!r} (01 is read)")
            self.ptr, self.endian, self.version = 8, "<", _version(raw[13:size])
            head_fmt, at, order = "<4siQqq", size, (0, 3, 2, 1, 4)  # code, SDNA, address, length, count
        else:
            raise CorruptFileError(None, f"bad Blender header {raw[:17]!r}")
        blocks: list[tuple] = []  # (code, offset, length, address, sdna, count), as ``Block`` fields
        unpack, step, n = struct.Struct(head_fmt).unpack_from, struct.calcsize(head_fmt), len(raw)
        i_len, i_addr, i_sdna, i_count = order[1], order[2], order[3], order[4]
        while True:
            if at + step > n:
                if raw[at:at + 4] == b"ENDB":  # a short final ENDB header, as some writers end the file
                    break
                raise CorruptFileError(None, f"truncated .blend: block header at offset {at} (no ENDB)")
            h = unpack(raw, at)
            at += step
            length = h[i_len]
            if h[0] == b"ENDB":
                break
            if length < 0 or at + length > n:
                raise CorruptFileError(None, f"truncated .blend: block {h[0]!r} of {length} bytes at offset {at}")
            blocks.append((h[0], at, length, h[i_addr], h[i_sdna], h[i_count]))  # a plain tuple: fast
            at += length
        self._raw_blocks = blocks
        dna = next((b for b in blocks if b[0] == b"DNA1"), None)
        if dna is None:
            raise CorruptFileError(None, "no DNA1 block (the struct descriptions)")
        self._read_dna(Block(*dna))
        self._by_address = {b[3]: b for b in blocks if b[3]}
        self._sorted: list[Block] | None = None  # for pointers into a block's middle, built on first need
        self._starts: list[int] = []

    # -- the SDNA ---------------------------------------------------------
    def _read_dna(self, block: Block) -> None:
        d, e = self.data, self.endian
        start = at = block.offset
        end = block.offset + block.length

        def align() -> int:  # 4-byte alignment is relative to the block's start, not the file's
            return start + ((at - start + 3) & ~3)

        def tag(t: bytes) -> None:
            nonlocal at
            if d[at:at + 4] != t:
                raise CorruptFileError(None, f"bad DNA1 block: {t!r} expected at offset {at}")
            at += 4

        def strings() -> list[bytes]:
            nonlocal at
            (count,) = struct.unpack_from(e + "i", d, at)
            at += 4
            if count < 0 or count > end - at:
                raise CorruptFileError(None, f"bad DNA1 block: {count} strings")
            out = d[at:end].split(b"\0", count)[:count]
            if len(out) < count:
                raise CorruptFileError(None, "bad DNA1 block: truncated string table")
            at += sum(map(len, out)) + count
            at = align()
            return out

        tag(b"SDNA")
        tag(b"NAME")
        names = strings()
        tag(b"TYPE")
        self.types = [t.decode("latin-1") for t in strings()]
        tag(b"TLEN")
        self.type_sizes = list(struct.unpack_from(f"{e}{len(self.types)}h", d, at))
        at += 2 * len(self.types)
        at = align()
        tag(b"STRC")
        (n_structs,) = struct.unpack_from(e + "i", d, at)
        at += 4
        shorts = np.frombuffer(d, np.dtype(e + "i2"), (end - at) // 2, at).tolist()
        index: dict[str, tuple[int, int]] = {}
        self.struct_names: list[str] = []
        k = 0
        for _ in range(n_structs):
            if k + 2 > len(shorts):
                raise CorruptFileError(None, "bad DNA1 block: truncated struct table")
            t, n_fields = shorts[k], shorts[k + 1]
            if not 0 <= t < len(self.types) or n_fields < 0 or k + 2 + 2 * n_fields > len(shorts):
                raise CorruptFileError(None, f"bad DNA1 block: struct type {t} with {n_fields} fields")
            self.struct_names.append(self.types[t])
            index[self.types[t]] = (k + 2, n_fields)
            k += 2 + 2 * n_fields
        self.sizes = dict(zip(self.types, self.type_sizes))
        self.structs = _Structs(self, index, shorts, names)

    # -- reading ----------------------------------------------------------
    def struct_of(self, block: Block) -> str:
        if not 0 <= block.sdna < len(self.struct_names):
            raise CorruptFileError(None, f"block {block.code!r} has SDNA index {block.sdna} out of range")
        return self.struct_names[block.sdna]

    def has(self, struct_name: str, field: str) -> bool:
        return field in self.structs.get(struct_name, {})

    def field(self, struct_name: str, field: str) -> Field:
        try:
            return self.structs[struct_name][field]
        except KeyError:
            raise UnsupportedFeatureError(
                None, f"Blender {self.version_text}: no {struct_name}.{field} in this file's DNA"
            ) from None

    @property
    def version_text(self) -> str:
        return f"{self.version // 100}.{self.version % 100}"

    def get(self, struct_name: str, base: int, field: str):
        """One field of the struct at file offset ``base``: number, pointer, bytes (char arrays) or array."""
        f = self.field(struct_name, field)
        at = base + f.offset
        if at + f.size > len(self.data):
            raise CorruptFileError(None, f"{struct_name}.{field} at offset {at} is past the end of the file")
        if f.pointer and not f.dims:
            return struct.unpack_from(self.endian + ("Q" if self.ptr == 8 else "I"), self.data, at)[0]
        if f.type == "char" and f.dims:
            raw = self.data[at:at + f.size]
            return raw.split(b"\0", 1)[0]
        code = _CODES.get(f.type)
        if code is None:
            return at  # a nested struct: its offset, for further ``get`` calls
        count = f.size // self.sizes[f.type]
        if not f.dims:
            return struct.unpack_from(self.endian + code, self.data, at)[0]
        arr = np.frombuffer(self.data, np.dtype(self.endian + code), count, at).astype(np.float64)
        return arr.reshape(f.dims)

    def name(self, struct_name: str, base: int, field: str = "name") -> str:
        return self.get(struct_name, base, field).decode("utf-8", errors="replace")

    def resolve(self, address: int) -> tuple[Block, int] | None:
        """(block, byte offset in the file) an old address points at; None for null or unknown."""
        if not address:
            return None
        t = self._by_address.get(address)
        if t is not None:
            return Block(*t), t[1]
        if self._sorted is None:
            self._sorted = sorted((Block(*t) for t in self._by_address.values()), key=lambda blk: blk.address)
            self._starts = [blk.address for blk in self._sorted]
        k = bisect_right(self._starts, address) - 1
        if k >= 0:
            b = self._sorted[k]
            if address < b.address + b.length:
                return b, b.offset + address - b.address
        return None

    def listbase(self, struct_name: str, base: int, field: str) -> list[tuple[Block, int]]:
        """The items of a ``ListBase`` field (``first`` -> ``next`` ...), at most one pass over the blocks."""
        lb = self.get(struct_name, base, field)
        first = self.get("ListBase", lb, "first")
        out, seen = [], set()
        item = self.resolve(first)
        while item is not None and item[1] not in seen and len(out) <= len(self._raw_blocks):
            seen.add(item[1])
            out.append(item)
            item = self.resolve(struct.unpack_from(self.endian + ("Q" if self.ptr == 8 else "I"), self.data,
                                                   item[1])[0])  # ``next`` is every list item's first field
        return out

    def records(self, struct_name: str, base: int, count: int) -> np.ndarray:
        """(count,) numpy structured array of ``struct_name`` at file offset ``base``.

        Fields of primitive types and pointers only (nested structs are left
        out; read them with ``get``). Arrays keep their DNA dims.
        """
        fields = self.structs.get(struct_name)
        if fields is None:
            raise UnsupportedFeatureError(None, f"Blender {self.version_text}: no struct {struct_name} in the DNA")
        size = self.sizes[struct_name]
        if count < 0 or base < 0 or base + size * count > len(self.data):
            raise CorruptFileError(None, f"{count} x {struct_name} at offset {base} run past the end of the file")
        spec = {"names": [], "formats": [], "offsets": [], "itemsize": size}
        for f in fields.values():
            code = ("Q" if self.ptr == 8 else "I") if f.pointer else _CODES.get(f.type)
            if code is None or (f.pointer and f.dims):
                continue
            spec["names"].append(f.name)
            spec["formats"].append((np.dtype(self.endian + code), f.dims) if f.dims else np.dtype(self.endian + code))
            spec["offsets"].append(f.offset)
        return np.frombuffer(self.data, np.dtype(spec), count, base)

    def array(self, address: int, dtype: str, count: int, what: str) -> np.ndarray:
        """(count,) values of a raw array block (``dtype`` without byte order) at an old address."""
        hit = self.resolve(address)
        dt = np.dtype(self.endian + dtype)
        if hit is None:
            raise CorruptFileError(None, f"{what}: data block missing")
        block, at = hit
        if at + dt.itemsize * count > block.offset + block.length:
            raise CorruptFileError(None, f"{what}: {count} values do not fit its {block.length}-byte block")
        return np.frombuffer(self.data, dt, count, at)

    def of_code(self, code: bytes) -> list[Block]:
        code = code.ljust(4, b"\0")
        return [Block(*b) for b in self._raw_blocks if b[0] == code]

    @property
    def n_blocks(self) -> int:
        return len(self._raw_blocks)


_CODES = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I", "float": "f",
          "double": "d", "int64_t": "q", "uint64_t": "Q", "int8_t": "b", "uint8_t": "B", "int16_t": "h",
          "uint16_t": "H", "int32_t": "i", "uint32_t": "I"}


def _version(digits: bytes) -> int:
    if not digits.isdigit():
        raise CorruptFileError(None, f"bad Blender version {digits!r} in the header")
    return int(digits)
