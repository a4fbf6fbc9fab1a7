"""A small PNG decoder (zlib + the five scanline filters of the PNG
specification, section 9) so the tests can read what precast writes without
an imaging package: gray, gray + alpha, RGB and RGBA at 8 or 16 bits, not
interlaced."""

import struct
import zlib

CHANNELS = {0: 1, 4: 2, 2: 3, 6: 4}


def decode(data: bytes):
    """(width, height, bit depth, channels, rows of samples)."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        crc = struct.unpack(">I", data[pos + 8 + n : pos + 12 + n])[0]
        assert zlib.crc32(kind + body) == crc, f"bad CRC in {kind!r}"
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, colour, _, _, interlace = ihdr
    assert interlace == 0
    ch = CHANNELS[colour]
    bpp = ch * depth // 8
    raw = zlib.decompress(idat)
    stride = w * bpp
    prev = bytearray(stride)
    rows = []
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pr = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pr) & 255
            else:
                assert f == 0, f"filter {f}"
        prev = line
        if depth == 16:
            vals = list(struct.unpack(f">{w * ch}H", bytes(line)))
        else:
            vals = list(line)
        rows.append(vals if ch == 1 else [vals[i : i + ch] for i in range(0, len(vals), ch)])
    return w, h, depth, ch, rows
