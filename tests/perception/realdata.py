"""Locating and reading the real sensor data in ``../shared/data/real`` (see its README)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

CHECKOUT = Path(__file__).resolve().parents[2]


def real_data_dir() -> Path:
    return Path(os.environ.get("QUADNAV_REAL_DATA", CHECKOUT.parent / "shared" / "data" / "real"))


def need(sub: str) -> Path:
    p = real_data_dir() / sub
    if not p.exists():
        pytest.skip(f"real data {p} not present (set QUADNAV_REAL_DATA to the shared data/real folder)")
    return p


def lzf_decompress(data: bytes, out_len: int) -> bytes:
    """LibLZF decompression (PCL's binary_compressed), in plain Python."""
    out = bytearray(out_len)
    i = o = 0
    n = len(data)
    while i < n:
        ctrl = data[i]
        i += 1
        if ctrl < 32:  # literal run of ctrl + 1 bytes
            ln = ctrl + 1
            out[o:o + ln] = data[i:i + ln]
            i += ln
            o += ln
        else:  # back reference
            ln = ctrl >> 5
            ref = o - ((ctrl & 0x1F) << 8) - 1
            if ln == 7:
                ln += data[i]
                i += 1
            ref -= data[i]
            i += 1
            ln += 2
            if ref + ln <= o:
                out[o:o + ln] = out[ref:ref + ln]
                o += ln
            else:  # overlapping copy, byte by byte
                for _ in range(ln):
                    out[o] = out[ref]
                    o += 1
                    ref += 1
    if o != out_len:
        raise ValueError(f"LZF: got {o} bytes, expected {out_len}")
    return bytes(out)


def read_pcd_xyz(path: Path) -> np.ndarray:
    """x, y, z (H, W, 3) float32 of an organised PCD with fields x y z rgba (ascii/binary/binary_compressed)."""
    raw = path.read_bytes()
    header = {}
    pos = 0
    while True:
        end = raw.index(b"\n", pos)
        line = raw[pos:end].decode("ascii").strip()
        pos = end + 1
        if line.startswith("#") or not line:
            continue
        key, _, val = line.partition(" ")
        header[key] = val.split()
        if key == "DATA":
            break
    W, H = int(header["WIDTH"][0]), int(header["HEIGHT"][0])
    fields = header["FIELDS"]
    n = W * H
    kind = header["DATA"][0]
    if kind == "binary_compressed":
        csize, usize = np.frombuffer(raw[pos:pos + 8], np.uint32)
        buf = lzf_decompress(raw[pos + 8:pos + 8 + int(csize)], int(usize))
        cols = {f: np.frombuffer(buf, np.float32 if f != "rgba" else np.uint32, n, 4 * n * k)
                for k, f in enumerate(fields)}  # field after field (SoA)
    elif kind == "binary":
        rec = np.frombuffer(raw[pos:pos + 4 * len(fields) * n], np.float32).reshape(n, len(fields))
        cols = {f: rec[:, k] for k, f in enumerate(fields)}
    else:
        rec = np.loadtxt(raw[pos:].decode().splitlines(), dtype=np.float64)
        cols = {f: rec[:, k].astype(np.float32) for k, f in enumerate(fields)}
    return np.stack([cols["x"], cols["y"], cols["z"]], axis=-1).reshape(H, W, 3)
