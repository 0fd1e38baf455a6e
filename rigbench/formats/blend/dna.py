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


@dataclass(frozen=True)
class Block:
    """One file block: code, data offset and length in the file, old address, SDNA struct, count."""

    code: bytes
    offset: int
    length: int
    address: int
    sdna: int
    count: int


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
            at, large = 12, False
        elif raw[7:9].isdigit() and raw[9:10] == b"-":
            size, fmt_version = int(raw[7:9]), raw[10:12]
            if fmt_version != b"01" or raw[12:13] != b"v":
                raise UnsupportedFeatureError(None, f"Blender file format {fmt_version!r} (01 is read)")
            self.ptr, self.endian, self.version = 8, "<", _version(raw[13:size])
            head_fmt, at, large = "<4siQqq", size, True
        else:
            raise CorruptFileError(None, f"bad Blender header {raw[:17]!r}")
        self.blocks: list[Block] = []
        head = struct.Struct(head_fmt)
        n = len(raw)
        while True:
            if at + head.size > n:
                raise CorruptFileError(None, f"truncated .blend: block header at offset {at} (no ENDB)")
            if large:
                code, sdna, addr, length, count = head.unpack_from(raw, at)
            else:
                code, length, addr, sdna, count = head.unpack_from(raw, at)
            at += head.size
            if code == b"ENDB":
                break
            if length < 0 or at + length > n:
                raise CorruptFileError(None, f"truncated .blend: block {code!r} of {length} bytes at offset {at}")
            self.blocks.append(Block(code, at, length, addr, sdna, count))
            at += length
        dna = [b for b in self.blocks if b.code == b"DNA1"]
        if not dna:
            raise CorruptFileError(None, "no DNA1 block (the struct descriptions)")
        self._read_dna(dna[0])
        data_blocks = sorted((b for b in self.blocks if b.address), key=lambda b: b.address)
        self._starts = [b.address for b in data_blocks]
        self._sorted = data_blocks
        self.by_address = {b.address: b for b in data_blocks}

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

        def strings() -> list[str]:
            nonlocal at
            (count,) = struct.unpack_from(e + "i", d, at)
            at += 4
            out = []
            for _ in range(count):
                stop = d.index(b"\0", at, end)
                out.append(d[at:stop].decode("latin-1"))
                at = stop + 1
            at = align()
            return out

        tag(b"SDNA")
        tag(b"NAME")
        names = strings()
        tag(b"TYPE")
        types = strings()
        tag(b"TLEN")
        tlen = struct.unpack_from(f"{e}{len(types)}h", d, at)
        at += 2 * len(types)
        at = align()
        tag(b"STRC")
        (n_structs,) = struct.unpack_from(e + "i", d, at)
        at += 4
        self.struct_names: list[str] = []
        self.structs: dict[str, dict[str, Field]] = {}
        self.sizes = dict(zip(types, tlen))
        for _ in range(n_structs):
            t, n_fields = struct.unpack_from(e + "hh", d, at)
            at += 4
            raw = struct.unpack_from(f"{e}{2 * n_fields}h", d, at)
            at += 4 * n_fields
            fields, offset = {}, 0
            for ft, fn in zip(raw[0::2], raw[1::2]):
                name = names[fn]
                pointer = name.startswith("*") or name.startswith("(*")
                dims = tuple(int(x) for x in _ARRAY.findall(name))
                base = 1
                for x in dims:
                    base *= x
                size = (self.ptr if pointer else tlen[ft]) * base
                clean = name.lstrip("*(").split("[", 1)[0].split(")", 1)[0]
                fields[clean] = Field(clean, offset, types[ft], pointer, dims, size)
                offset += size
            self.struct_names.append(types[t])
            self.structs[types[t]] = fields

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
        b = self.by_address.get(address)
        if b is not None:
            return b, b.offset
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
        while item is not None and item[1] not in seen and len(out) <= len(self.blocks):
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
        return [b for b in self.blocks if b.code == code]


_CODES = {"char": "b", "uchar": "B", "short": "h", "ushort": "H", "int": "i", "uint": "I", "float": "f",
          "double": "d", "int64_t": "q", "uint64_t": "Q", "int8_t": "b", "uint8_t": "B", "int16_t": "h",
          "uint16_t": "H", "int32_t": "i", "uint32_t": "I"}


def _version(digits: bytes) -> int:
    if not digits.isdigit():
        raise CorruptFileError(None, f"bad Blender version {digits!r} in the header")
    return int(digits)
