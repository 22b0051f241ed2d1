"""A truncated recording opens with a warning and gives every complete chunk; a damaged one
raises RecordingError naming the file and the byte offset of the damaged chunk (the reader's
own message, as the CLI prints it)."""

import struct

import numpy as np
import pytest

import polypack

from conftest import decode_with_python_mcap

MAGIC = b"\x89MCAP0\r\n"
CHUNK = 0x06


def chunks(data: bytes):
    """(start, end, records_start, records_len) of every chunk record, by walking the MCAP
    record framing (opcode u8, length u64 LE, body)."""
    out, at = [], len(MAGIC)
    while at + 9 <= len(data):
        opcode, length = data[at], struct.unpack_from("<Q", data, at + 1)[0]
        body = at + 9
        if opcode == CHUNK:
            # start, end times, uncompressed size (3 × u64), crc (u32), compression (string).
            p = body + 8 * 3 + 4
            (name_len,) = struct.unpack_from("<I", data, p)
            p += 4 + name_len
            (records_len,) = struct.unpack_from("<Q", data, p)
            out.append((at, body + length, p + 8, records_len))
        if opcode == 0x02:  # footer
            break
        at = body + length
    return out


def test_truncated_file_warns_and_keeps_complete_chunks(golden, tmp_path):
    data = golden.read_bytes()
    cs = chunks(data)
    assert len(cs) >= 3
    cut = cs[1][0] + 100  # inside the second chunk
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    with pytest.warns(RuntimeWarning, match=r"truncated: the first \d+ of \d+ bytes") as w:
        rec = polypack.open(path)
    assert str(path) in str(w[0].message)
    assert not rec.complete and rec.truncation is not None
    # Exactly what the pure-Python reader reads before the cut, and a prefix of the full file.
    expected = decode_with_python_mcap(path, stop_at_error=True)
    full = polypack.open(golden)
    assert {t: len(m) for t, m in expected.items()} == {
        t: len(v) for t, v in rec.topics.items() if len(v)}
    for name, topic in rec.topics.items():
        whole = full[name]
        assert len(topic) < len(whole) or name == "/sample"
        assert np.array_equal(topic.log_time, whole.log_time[:len(topic)])
        for field in topic.fields:
            if isinstance(topic[field], list):
                assert topic[field] == whole[field][:len(topic)]
            else:
                assert all(np.array_equal(topic.values(field, k), whole.values(field, k))
                           for k in range(len(topic))), f"{name}.{field}"
    with pytest.warns(RuntimeWarning, match="truncated"):
        a = polypack.analyze(str(path))
    assert a["truncated"]


def test_damaged_chunk_raises_with_its_byte_offset(golden, tmp_path):
    data = bytearray(golden.read_bytes())
    start, _, records, length = chunks(bytes(data))[1]
    data[records + length // 2] ^= 0x5A
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    with pytest.raises(polypack.RecordingError, match=f"byte offset {start}") as e:
        polypack.open(path)
    assert str(path) in str(e.value)
    assert e.value.offset == start
    with pytest.raises(polypack.RecordingError, match=f"byte offset {start}"):
        polypack.analyze(str(path))


def test_not_a_recording_raises(tmp_path):
    path = tmp_path / "text.mcap"
    path.write_text("hello")
    with pytest.raises(polypack.RecordingError, match="not an MCAP recording"):
        polypack.open(path)
    with pytest.raises(polypack.RecordingError, match="cannot open"):
        polypack.open(tmp_path / "missing.mcap")
