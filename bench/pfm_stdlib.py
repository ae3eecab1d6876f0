#!/usr/bin/env python3
"""PFM images and their differences with the standard library only, for the GPU machine (which
has no numpy). bench/render_bench.py's read_pfm/image_errors are the numpy versions used on the
build machine; both measure the RGB channels.

    python3 bench/pfm_stdlib.py IMAGE REFERENCE   ->  {"rmse": ..., "max_error": ...}
"""
import array
import json
import math
import sys


def pfm_header(data, path):
    """(magic, width, height, scale, offset of the pixels) of a PFM file's bytes: header
    "PF\\n W H\\n scale\\n" ("Pf": grey), rows bottom to top, little endian if scale < 0."""
    tok, pos = [], 0
    while len(tok) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        tok.append(data[start:pos].decode("ascii"))
    if tok[0] not in ("PF", "Pf"):
        raise ValueError(f"{path}: not a PFM file (magic {tok[0]!r})")
    return tok[0], int(tok[1]), int(tok[2]), float(tok[3]), pos + 1  # one whitespace byte after the scale


def read_pfm_rgb(path):
    """The floats of a PFM ("PF" colour or "Pf" grey), in file order."""
    with open(path, "rb") as f:
        data = f.read()
    _, _, _, scale, pos = pfm_header(data, path)
    a = array.array("f")
    a.frombytes(data[pos:])
    if scale > 0:  # big endian
        a.byteswap()
    return a


def errors(path, ref_path):
    a, b = read_pfm_rgb(path), read_pfm_rgb(ref_path)
    if len(a) != len(b):
        raise ValueError(f"{path}: {len(a)} values, reference {len(b)}")
    sq, mx = 0.0, 0.0
    for x, y in zip(a, b):
        d = abs(x - y)
        sq += d * d
        mx = max(mx, d)
    return {"rmse": math.sqrt(sq / max(len(a), 1)), "max_error": mx}


if __name__ == "__main__":
    print(json.dumps(errors(sys.argv[1], sys.argv[2])))
