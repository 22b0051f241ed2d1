#!/usr/bin/env python3
"""Measure how recorded frames compress under other chunk sizes, codecs and message layouts.

    polypack run SCENE.toml --out out/raw    # a scene recording every topic every step,
                                             # with [recording] compression = "none"
    python tools/recording_layouts.py out/raw/run.mcap

The numbers of docs/recording.md ("Smaller files") come from here, on the bundled scene. Four
windows of 1 000 consecutive steps (t = 0.1, 0.8, 1.5, 2.0 t0) are read from the file; each
layout re-encodes their messages (the protobuf wire format is rewritten field by field, so a
layout that would need a new schema is measured without one), cuts them into chunks as the
recorder does and compresses every chunk. Sizes are relative to the encoded messages as
recorded, so layouts that drop bytes show their real saving. Speeds are of this Python process
(the C libraries zstandard and lz4 behind it), one thread, on a loaded machine: compare them
within a row, not with the Rust recorder's (benches/record.rs).

Needs the packages of tools/README.md (mcap, numpy; zstandard and lz4 come with mcap).
"""
import sys
import time

import lz4.frame
import numpy as np
import zstandard
from mcap.reader import make_reader

WINDOWS = [(0.1, 0.14), (0.8, 0.84), (1.5, 1.54), (2.0, 2.04)]  # t0
MESSAGE_OVERHEAD = 31  # record head and message header per message in a chunk


def read_windows(path):
    windows = {w: [] for w in WINDOWS}
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            t = message.log_time / 1e9
            for w in WINDOWS:
                if w[0] <= t < w[1]:
                    windows[w].append((channel.topic, bytes(message.data)))
    return windows


def varint(b, i):
    value = shift = 0
    while True:
        c = b[i]
        i += 1
        value |= (c & 0x7F) << shift
        shift += 7
        if c < 0x80:
            return value, i


def enc_varint(v):
    out = bytearray()
    while True:
        c, v = v & 0x7F, v >> 7
        out.append(c | 0x80 if v else c)
        if not v:
            return bytes(out)


def fields(b):
    """The top-level fields of a message: (number, wire type, whole field, payload)."""
    i, out = 0, []
    while i < len(b):
        start = i
        key, i = varint(b, i)
        number, wire = key >> 3, key & 7
        payload_at = i
        if wire == 0:
            _, i = varint(b, i)
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        elif wire == 2:
            n, payload_at = varint(b, i)
            i = payload_at + n
        out.append((number, wire, b[start:i], b[payload_at:i]))
    return out


def reorder(b, order):
    by = {}
    for f in fields(b):
        by.setdefault(f[0], []).append(f[2])
    rest = [f[2] for f in fields(b) if f[0] not in order]
    return b"".join(x for n in order for x in by.get(n, [])) + b"".join(rest)


def drop(b, numbers):
    return b"".join(f[2] for f in fields(b) if f[0] not in numbers)


def shuffle_doubles(b):
    """Reference only (no longer protobuf): the bytes of every packed double array transposed."""
    out = []
    for number, wire, whole, payload in fields(b):
        if wire == 2 and len(payload) % 8 == 0 and len(payload) >= 16:
            a = np.frombuffer(payload, dtype=np.uint8).reshape(-1, 8).T.tobytes()
            out.append(whole[: len(whole) - len(payload)] + a)
        else:
            out.append(whole)
    return b"".join(out)


def xor_delta(messages, topic, key_fields, double_fields):
    """Reference only (needs the previous frame to decode): each double XORed with the same
    contact's (or particle's) previous value and written as a packed uint64 varint, when the
    frame has the same keys (contact pairs) as the previous one."""
    previous, out = None, []
    for t, b in messages:
        if t != topic:
            out.append((t, b))
            continue
        fs = {f[0]: f for f in fields(b)}
        keys = tuple(fs[n][3] if n in fs else b"" for n in key_fields)
        now = {n: np.frombuffer(fs[n][3], "<u8") if n in fs else np.zeros(0, "<u8")
               for n in double_fields}
        if previous is not None and previous[0] == keys:
            body = b"".join(fs[n][2] for n in fs if n not in double_fields and n not in key_fields)
            for n in double_fields:
                packed = b"".join(enc_varint(int(v)) for v in now[n] ^ previous[1][n])
                body += enc_varint(n << 3 | 2) + enc_varint(len(packed)) + packed
            out.append((t, body))
        else:
            out.append((t, b))
        previous = (keys, now)
    return out


def chunks(data, size):
    current, n = [], 0
    for m in data:
        current.append(m)
        n += len(m) + MESSAGE_OVERHEAD
        if n >= size:
            yield b"".join(current)
            current, n = [], 0
    if current:
        yield b"".join(current)


def codec(level):
    return zstandard.ZstdCompressor(level=level).compress


# Each layout at the default (zstd -3), level 1, level 3 (main's) and lz4; the file as recorded
# at every level worth a look.
CODECS = [("zstd -3", codec(-3)), ("zstd 1", codec(1)), ("zstd 3", codec(3)),
          ("lz4", lz4.frame.compress)]
ALL_CODECS = [("zstd -5", codec(-5)), ("zstd -3", codec(-3)), ("zstd -1", codec(-1)),
              ("zstd 1", codec(1)), ("zstd 3", codec(3)), ("zstd 6", codec(6)),
              ("zstd 9", codec(9)), ("zstd 19", codec(19)), ("lz4", lz4.frame.compress)]


def measure(name, data, base, size=1 << 20, codecs=CODECS):
    raw = sum(len(m) + MESSAGE_OVERHEAD for m in data)
    cells = []
    for cname, compress in codecs:
        parts = list(chunks(data, size))
        started = time.perf_counter()
        compressed = sum(len(compress(p)) for p in parts)
        seconds = time.perf_counter() - started
        cells.append(f"{cname} {compressed / base:.3f} ({raw / seconds / 1e6:.0f} MB/s)")
    print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


def main(path):
    for w, messages in read_windows(path).items():
        data = [b for _, b in messages]
        base = sum(len(m) + MESSAGE_OVERHEAD for m in data)
        print(f"\n### t = {w[0]} … {w[1]} t0: {len(data)} messages, {base / 1e6:.1f} MB\n")
        measure("as recorded, 1 MiB chunks", data, base, codecs=ALL_CODECS)
        for size in (256 << 10, 4 << 20, 16 << 20):
            measure(f"as recorded, {size >> 10} KiB chunks", data, base, size=size)
        contacts_xy = [1, 2, 3, 4, 5, 14, 16, 7, 6, 15, 17, 8, 9, 10, 11, 12, 13, 18]
        contacts_forces = [1, 2, 3, 4, 12, 13, 11, 18, 10, 9, 7, 8, 5, 6, 14, 15, 16, 17]
        particles_pairs = [1, 2, 3, 6, 4, 7, 5, 8]
        for name, topic, change in [
            ("contacts: x-like arrays, then y-like", "/contacts", lambda b: reorder(b, contacts_xy)),
            ("contacts: forces first", "/contacts", lambda b: reorder(b, contacts_forces)),
            ("particles: x vx y vy angle omega", "/particles", lambda b: reorder(b, particles_pairs)),
            ("contacts without i, j, sliding (a delta topic's bound)", "/contacts",
             lambda b: drop(b, {3, 4, 18})),
        ]:
            measure(name, [change(b) if t == topic else b for t, b in messages], base)
        grouped = [b for topic in ("/particles", "/contacts", "/membrane", "/state")
                   for t, b in messages if t == topic]
        measure("topics grouped, not in time order (reference)", grouped, base)
        shuffled = [shuffle_doubles(b) if t != "/state" else b for t, b in messages]
        measure("doubles byte-shuffled, not protobuf (reference)", shuffled, base)
        delta = xor_delta(messages, "/contacts", [3, 4], list(range(5, 18)))
        delta = xor_delta(delta, "/particles", [], [3, 4, 5, 6, 7, 8])
        measure("XOR with the previous frame, contacts and particles (reference)",
                [b for _, b in delta], base)


if __name__ == "__main__":
    main(sys.argv[1])
