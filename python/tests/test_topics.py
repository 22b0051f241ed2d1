"""Every field of every message, as polypack.open gives it, equals what the pure-Python MCAP
reader (PyPI mcap + mcap-protobuf-support, decoding from the schema in the file) decodes from
the same file, bit for bit, and every field of the current schema has its column (a file
written before a field existed has that field's default, as in Rust)."""

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.descriptor import FieldDescriptor

import polypack

from conftest import decode_with_python_mcap


def _repeated(field) -> bool:
    is_repeated = getattr(field, "is_repeated", None)
    return is_repeated if is_repeated is not None else field.label == FieldDescriptor.LABEL_REPEATED


def flatten(message, prefix=""):
    """(column name, value, repeated) of every field, nested messages as `name.field` with
    `has_name`, as polypack's columns name them."""
    for field in message.DESCRIPTOR.fields:
        name = prefix + field.name
        if field.type == FieldDescriptor.TYPE_MESSAGE:
            yield prefix + "has_" + field.name, message.HasField(field.name), False
            yield from flatten(getattr(message, field.name), name + ".")
        elif _repeated(field):
            yield name, list(getattr(message, field.name)), True
        else:
            yield name, getattr(message, field.name), False


def same(got, expected, repeated: bool) -> bool:
    if repeated:
        got = np.asarray(got)
        want = np.asarray(expected, dtype=got.dtype)
        return got.shape == want.shape and got.tobytes() == want.tobytes()
    if isinstance(expected, str):
        return got == expected
    if isinstance(expected, float):
        return np.float64(got).tobytes() == np.float64(expected).tobytes()
    return type(expected)(got) == expected


def current_schema():
    """Message classes of polypack's schema as this build embeds it (full name → class)."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(polypack._polypack.file_descriptor_set())
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return lambda name: message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def check_every_field(path):
    schema = current_schema()
    expected = decode_with_python_mcap(path)
    rec = polypack.open(path)
    assert set(rec.topics) == set(expected), (set(rec.topics), set(expected))
    for topic, messages in expected.items():
        t = rec[topic]
        assert len(t) == len(messages), topic
        current = schema(messages[0][1].DESCRIPTOR.full_name)
        names = [name for name, _, _ in flatten(current())]
        assert t.fields == names, f"{topic}: columns {t.fields} vs schema {names}"
        for k, (log_time, decoded) in enumerate(messages):
            assert int(t.log_time[k]) == log_time
            # The file's fields as decoded from its own schema, with the current schema's
            # defaults for fields newer than the file.
            message = current.FromString(decoded.SerializeToString())
            for name, value, repeated in flatten(decoded):
                assert same(t.values(name, k), value, repeated), f"{topic}[{k}].{name}"
            for name, value, repeated in flatten(message):
                assert same(t.values(name, k), value, repeated), f"{topic}[{k}].{name}"
    return rec, expected


def test_golden_every_field_equals_the_python_reader(golden):
    rec, _ = check_every_field(golden)
    # /particles has a fixed width: (frames, particles).
    assert rec["/particles"]["x"].shape == (len(rec["/particles"]), 16)
    assert rec.sample is not None and rec.scene is not None
    assert rec.run_metadata["schema_version"] == polypack.SCHEMA_VERSION


def test_probe_every_field_equals_the_python_reader(probe_recording):
    rec, expected = check_every_field(probe_recording)
    assert "/probe" in expected
    phases = [s["phase_name"] for s in rec.probe_states()]
    assert phases[0] == "PROBE_PHASE_BASE" and "PROBE_PHASE_UNLOADED" in phases


def test_failure_every_field_equals_the_python_reader(failure_recording):
    _, expected = check_every_field(failure_recording)
    assert "/failure" in expected


def test_ragged_fields_are_flat_with_offsets(golden):
    rec = polypack.open(golden)
    membrane = rec["/membrane"]
    offsets = membrane.offsets["x"]
    assert len(offsets) == len(membrane) + 1 and offsets[-1] == len(membrane["x"])
    if membrane["x"].ndim == 1:
        k = len(membrane) // 2
        assert np.array_equal(membrane.values("x", k), membrane["x"][offsets[k]:offsets[k + 1]])


def test_time_selection_and_topics(golden):
    full = polypack.open(golden)
    t = full["/state"].time
    start, end = float(t[len(t) // 3]), float(t[2 * len(t) // 3])
    part = polypack.open(golden, topics=["/state", "/particles"], start=start, end=end)
    assert set(part.topics) == {"/state", "/particles"}
    for name in part.topics:
        want = full[name].between(start, end)
        got = part[name]
        assert np.array_equal(got.log_time, want.log_time)
        for field in want.fields:
            assert np.array_equal(np.asarray(got[field]), np.asarray(want[field])), field
    with pytest.raises(ValueError, match="not a polypack topic"):
        polypack.open(golden, topics=["/nope"])


def test_frames_join_the_raw_frames_of_each_step(golden):
    rec = polypack.open(golden)
    frames = list(rec.frames())
    assert len(frames) == len(rec["/state"])
    relaxed = list(rec.relaxed_states())
    assert len(relaxed) == int(np.sum(rec["/state"]["relaxed"])) >= 2
    for f in relaxed:
        assert f.state["relaxed"] and f.particles["step"] == f.step
    with_contacts = [f for f in frames if f.contacts is not None]
    assert len(with_contacts) == len(rec["/contacts"])
    assert rec.frame_at_step(frames[-1].step).step == frames[-1].step
