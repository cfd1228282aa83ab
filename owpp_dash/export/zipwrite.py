"""A small ZIP writer whose members may contain parts compressed once and reused.

``figures.html`` embeds plotly.js, 4.8 MB that are the same in every export;
deflating them is most of an export's time. :class:`ZipWriter` lets a member
be written from parts: plain bytes, deflated as the member is written, and
:class:`Deflated` parts compressed once (per process) and spliced in. A raw
deflate stream is a sequence of blocks, and one compressor's output flushed
with ``Z_SYNC_FLUSH`` ends on a byte boundary without the final-block bit, so
independently compressed parts concatenate into one valid stream (no back
reference crosses a part boundary). The CRC-32 is computed over the
uncompressed parts in order.

The archive is a plain ZIP (PKWARE APPNOTE 6.3: local headers, central
directory, end record; method 8 "deflate", no ZIP64, so every member and the
archive stay below 4 GiB), readable by :mod:`zipfile` and every unzip tool.
"""

from __future__ import annotations

import io
import struct
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["Deflated", "ZipWriter", "deflated"]

LEVEL = 6
"""zlib compression level of :func:`deflated` and the default of :class:`ZipWriter`
(zipfile's default)."""
_LOCAL = struct.Struct("<IHHHHHIIIHH")
_CENTRAL = struct.Struct("<IHHHHHHIIIHHHHHII")
_END = struct.Struct("<IHHHHIIH")
_UTF8 = 0x800          # general-purpose flag bit 11: the name is UTF-8
_LIMIT = 0xFFFFFFFF


@dataclass(frozen=True)
class Deflated:
    """A part compressed once: its raw deflate blocks (sync-flushed) and its bytes.

    Attributes
    ----------
    raw : bytes
        The uncompressed bytes (for the member's CRC-32).
    blocks : bytes
        Raw deflate data (no zlib header), ending with a sync flush.
    """

    raw: bytes
    blocks: bytes


def deflated(raw: bytes, level: int = LEVEL) -> Deflated:
    """Compress ``raw`` into a :class:`Deflated` part (zlib ``level``, 0-9)."""
    c = zlib.compressobj(level, zlib.DEFLATED, -15)
    return Deflated(raw, c.compress(raw) + c.flush(zlib.Z_SYNC_FLUSH))


def _dos_time(t: float) -> tuple[int, int]:
    lt = time.localtime(t)
    year = max(1980, lt.tm_year)
    return ((lt.tm_hour << 11) | (lt.tm_min << 5) | (lt.tm_sec // 2),
            ((year - 1980) << 9) | (lt.tm_mon << 5) | lt.tm_mday)


class ZipWriter:
    """Write a ZIP archive in memory, member by member; :meth:`getvalue` ends it.

    Parameters
    ----------
    level : int
        zlib compression level (0-9) of the parts given as bytes.
    """

    def __init__(self, level: int = LEVEL) -> None:
        if not 0 <= level <= 9:
            raise ValueError(f"the compression level must be 0-9, got {level}")
        self.level = int(level)
        self._buf = io.BytesIO()
        self._central: list[bytes] = []
        self._names: set[str] = set()
        self._time = _dos_time(time.time())

    def add(self, name: str, data: bytes | str) -> None:
        """A member from bytes (text is encoded as UTF-8), deflated."""
        self.add_parts(name, [data.encode() if isinstance(data, str) else data])

    def add_parts(self, name: str, parts: Sequence[bytes | Deflated]) -> None:
        """A member made of ``parts`` in order; :class:`Deflated` parts are spliced as they are.

        Raises
        ------
        ValueError
            For a name already written, or a member of 4 GiB or more.
        """
        if name in self._names:
            raise ValueError(f"the archive already has a member {name!r}")
        crc, size, out = 0, 0, []
        for p in parts:
            raw = p.raw if isinstance(p, Deflated) else p
            crc = zlib.crc32(raw, crc)
            size += len(raw)
            if isinstance(p, Deflated):
                out.append(p.blocks)
            elif p:
                c = zlib.compressobj(self.level, zlib.DEFLATED, -15)
                out.append(c.compress(p) + c.flush(zlib.Z_SYNC_FLUSH))
        out.append(b"\x03\x00")      # an empty final fixed-Huffman block ends the stream
        data = b"".join(out)
        offset = self._buf.tell()
        if max(size, len(data), offset) >= _LIMIT:
            raise ValueError(f"member {name!r} or the archive reaches 4 GiB (no ZIP64 here)")
        fname = name.encode()
        flags = 0 if fname.isascii() else _UTF8
        tm, dt = self._time
        self._buf.write(_LOCAL.pack(0x04034B50, 20, flags, 8, tm, dt, crc, len(data), size,
                                    len(fname), 0) + fname)
        self._buf.write(data)
        self._central.append(_CENTRAL.pack(0x02014B50, 20, 20, flags, 8, tm, dt, crc, len(data),
                                           size, len(fname), 0, 0, 0, 0, 0o100644 << 16,
                                           offset) + fname)
        self._names.add(name)

    def getvalue(self) -> bytes:
        """The archive: the members written so far, the central directory and the end record."""
        start = self._buf.tell()
        cd = b"".join(self._central)
        end = _END.pack(0x06054B50, 0, 0, len(self._central), len(self._central), len(cd),
                        start, 0)
        return self._buf.getvalue() + cd + end
