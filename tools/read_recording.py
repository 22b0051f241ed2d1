#!/usr/bin/env python3
"""Read a polypack recording (MCAP + protobuf) into numpy arrays: an example to start from.

    python tools/read_recording.py REC.mcap          # a human summary
    python tools/read_recording.py REC.mcap --json   # the same numbers as one JSON object

Needs the PyPI packages mcap, mcap-protobuf-support and numpy (see tools/README.md). Messages are
decoded from the protobuf schema stored in the file itself (proto/polypack/v1/recording.proto):
no generated code. Units are polypack's dimensionless ones (lengths in cells, time in t0).
"""
import argparse
import json

import numpy as np
from mcap.reader import NonSeekingReader
from mcap_protobuf.decoder import DecoderFactory

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("recording", help="a .mcap file written by `polypack run`")
parser.add_argument("--json", action="store_true", help="print one JSON object")
args = parser.parse_args()

# Stream the file front to back, in file order. polypack writes in time order, so this is also
# time order, and it works on an unfinished file (a crashed or still-running run has no summary
# section): every complete chunk before the cut is read, then the reader raises.
# (For a finished file, mcap.reader.make_reader(...).iter_decoded_messages() is the usual way.)
particle_times, positions = [], []  # per /particles frame: t, and an array (particles, 2)
contact_times, normals = [], []  # per /contacts frame: log_time, and n̂ as (contacts, 2)
relaxed_log_times = set()  # log_time of every /state with relaxed = true
events = []  # (t, kind name, stage name, message) per /events message
gaps = []  # per /gaps message: frames of a topic the recorder dropped while it was behind
messages, last_log_time, stopped = 0, 0, None
with open(args.recording, "rb") as f:
    reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
    try:
        for schema, channel, message, m in reader.iter_decoded_messages(log_time_order=False):
            messages, last_log_time = messages + 1, message.log_time
            t = message.log_time / 1e9  # log_time = round(t * 1e9), t in t0
            if channel.topic == "/particles":
                particle_times.append(t)
                positions.append(np.column_stack([m.x, m.y]))
            elif channel.topic == "/contacts":
                contact_times.append(message.log_time)
                normals.append(np.column_stack([m.nx, m.ny]).reshape(-1, 2))
            elif channel.topic == "/state" and m.relaxed:
                relaxed_log_times.add(message.log_time)
            elif channel.topic == "/events":
                # Enum values arrive as ints; the schema in the file knows their names.
                kind = m.DESCRIPTOR.fields_by_name["kind"].enum_type.values_by_number[m.kind]
                events.append((t, kind.name, m.stage_name, m.message))
            elif channel.topic == "/gaps":
                # Only topics the scene lets the recorder drop (recording.drop_when_behind) have
                # gaps: every frame of that topic from first_step to last_step is missing.
                gaps.append({"topic": m.topic, "frames": m.frames, "first_step": m.first_step,
                             "last_step": m.last_step, "first_time": m.first_time,
                             "last_time": m.last_time})
    except Exception as error:  # the file ends early (or is damaged): keep what was read
        stopped = type(error).__name__ + (f": {error}" if str(error) else "")

times = np.array(particle_times)  # (frames,)
xy = np.stack(positions) if positions else np.zeros((0, 0, 2))  # (frames, particles, 2)
# One summary per /contacts frame. It is "relaxed" when a /state at the same log_time says so
# (the end of a stage); the others are contact networks on the way.
contacts = []
for log_time, n in zip(contact_times, normals):
    contacts.append({
        "time": log_time / 1e9,
        "relaxed": log_time in relaxed_log_times,
        "count": len(n),
        # |n_y| is 1 for a vertical normal, 0 for a horizontal one: a one-number anisotropy.
        "mean_abs_ny": float(np.abs(n[:, 1]).mean()) if len(n) else None,
    })

if args.json:
    print(json.dumps({
        "file": args.recording,
        "complete": stopped is None,
        "stopped": stopped,
        "messages": messages,
        "last_time": last_log_time / 1e9,
        "particle_frames": xy.shape[0],
        "particles": xy.shape[1],
        "times": times.tolist(),
        # A running sum (cumsum) adds frame by frame, particle by particle, exactly like a plain
        # loop elsewhere would; np.sum adds pairwise and may differ in the last bits.
        "x_sum": float(np.cumsum(xy[:, :, 0])[-1]) if xy.size else 0.0,
        "contacts": contacts,
        "events": [kind for _, kind, _, _ in events],
        "gaps": gaps,
    }, allow_nan=False))
else:
    print(f"{args.recording}: {messages} messages up to t = {last_log_time / 1e9:g} t0")
    if stopped:
        print(f"  TRUNCATED: reading stopped at a cut or damage ({stopped}); all before was read")
    print(f"/particles: {xy.shape[0]} frames of {xy.shape[1]} particles, positions {xy.shape}")
    if len(times):
        mean = xy.mean(axis=1)
        print(f"  t = {times[0]:g} .. {times[-1]:g} t0; mean centroid moves from "
              f"({mean[0, 0]:.4f}, {mean[0, 1]:.4f}) to ({mean[-1, 0]:.4f}, {mean[-1, 1]:.4f})")
    print(f"/contacts: {len(contacts)} frames (every frame; * = at a relaxed state)")
    for c, n in zip(contacts, normals):
        # Orientation of the normal in [0°, 180°) and a 6-bin histogram of it: N(φ) in miniature.
        phi = np.degrees(np.arctan2(n[:, 1], n[:, 0])) % 180.0
        hist, _ = np.histogram(phi, bins=6, range=(0.0, 180.0))
        ny = "-" if c["mean_abs_ny"] is None else f"{c['mean_abs_ny']:.4f}"
        print(f"  {'*' if c['relaxed'] else ' '} t = {c['time']:<10g} {c['count']:4d} contacts, "
              f"mean |n_y| = {ny}, per 30° from 0°: {hist.tolist()}")
    if gaps:
        print(f"/gaps: {sum(g['frames'] for g in gaps)} frames dropped while the recording was "
              f"behind the engine, in {len(gaps)} gaps")
        for g in gaps:
            print(f"  {g['topic']:<12} {g['frames']:6d} frames, steps {g['first_step']} .. "
                  f"{g['last_step']} (t = {g['first_time']:g} .. {g['last_time']:g} t0)")
    print(f"/events: {len(events)}")
    for t, kind, stage, text in events:
        print(f"  t = {t:<10g} {kind.removeprefix('EVENT_KIND_'):<14} {stage:<10} {text}")
