"""A small animated-GIF (GIF89a) encoder: fixed palette, LZW, looping — numpy only.

Used when Pillow is not installed. Frames are RGB bytes whose colours all
belong to the palette (the renderer draws without anti-aliasing); a colour
outside it is mapped to palette entry 0.
"""

from __future__ import annotations

import struct

import numpy as np


def _indices(rgb: bytes, width: int, height: int, keys: np.ndarray, order: np.ndarray) -> bytes:
    a = np.frombuffer(rgb, dtype=np.uint8).reshape(height * width, 3).astype(np.uint32)
    packed = (a[:, 0] << 16) | (a[:, 1] << 8) | a[:, 2]
    pos = np.searchsorted(keys, packed)
    pos = np.minimum(pos, len(keys) - 1)
    idx = np.where(keys[pos] == packed, order[pos], 0)
    return idx.astype(np.uint8).tobytes()


def lzw_encode(data: bytes, min_code_size: int) -> bytes:
    """GIF-flavoured LZW of ``data`` (palette indices < 2**min_code_size), as raw bytes."""
    clear, eoi = 1 << min_code_size, (1 << min_code_size) + 1
    out = bytearray()
    acc = nbits = 0

    def put(code, size):
        nonlocal acc, nbits
        acc |= code << nbits
        nbits += size
        while nbits >= 8:
            out.append(acc & 0xFF)
            acc >>= 8
            nbits -= 8

    size = min_code_size + 1
    table = {}
    nxt = eoi + 1
    put(clear, size)
    if not data:
        put(eoi, size)
    else:
        w = data[0]
        for k in data[1:]:
            key = (w << 8) | k
            code = table.get(key)
            if code is not None:
                w = code
                continue
            put(w, size)
            table[key] = nxt
            nxt += 1
            if nxt == (1 << size) + 1 and size < 12:
                size += 1
            elif nxt == 4096:                 # table full: start over
                put(clear, size)
                table = {}
                nxt = eoi + 1
                size = min_code_size + 1
            w = k
        put(w, size)
        put(eoi, size)
    if nbits:
        out.append(acc & 0xFF)
    return bytes(out)


def _blocks(data: bytes) -> bytes:
    parts = [bytes([len(data[i:i + 255])]) + data[i:i + 255] for i in range(0, len(data), 255)]
    return b"".join(parts) + b"\x00"


def encode_gif(frames, width: int, height: int, palette, delay_cs: int = 7) -> bytes:
    """An endlessly looping GIF of ``frames`` (RGB bytes), ``delay_cs`` hundredths of a second each."""
    bits = max(2, (len(palette) - 1).bit_length())
    n = 1 << bits
    colours = list(palette) + [(0, 0, 0)] * (n - len(palette))
    packed = np.array([(r << 16) | (g << 8) | b for r, g, b in palette], dtype=np.uint32)
    order = np.argsort(packed, kind="stable")
    keys = packed[order]
    out = bytearray(b"GIF89a")
    out += struct.pack("<HHBBB", width, height, 0x80 | ((bits - 1) << 4) | (bits - 1), 0, 0)
    out += bytes(c for rgb in colours for c in rgb)
    out += b"\x21\xff\x0bNETSCAPE2.0\x03\x01\x00\x00\x00"
    for rgb in frames:
        out += b"\x21\xf9\x04" + struct.pack("<BHB", 0x04, int(delay_cs), 0) + b"\x00"
        out += b"\x2c" + struct.pack("<HHHHB", 0, 0, width, height, 0)
        out += bytes([bits]) + _blocks(lzw_encode(_indices(rgb, width, height, keys, order), bits))
    out += b"\x3b"
    return bytes(out)
