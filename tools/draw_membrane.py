#!/usr/bin/env python3
"""Draw part of a recorded packing: polygons, the membrane and its loads, contact force chains.

    python tools/draw_membrane.py REC.mcap 1.5 1.8 --box 7 11 -0.5 3 --mark 9 --out corner.png

One panel per time (the nearest /particles frame; /membrane and /contacts of the nearest time, if
recorded). Membrane: A segments blue, B segments pink, each load as an arrow at the segment's
midpoint (--fscale length per unit force); nodes as dots. Contacts: a line between the centroids,
width ∝ f_n, orange when sliding. Needs mcap, mcap-protobuf-support, numpy and matplotlib. The
figures of docs/membrane.md were drawn with it.
"""
import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mcap.reader import NonSeekingReader
from mcap_protobuf.decoder import DecoderFactory

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("recording")
ap.add_argument("times", type=float, nargs="+", help="times (t0) to draw")
ap.add_argument("--box", type=float, nargs=4, metavar=("X0", "X1", "Y0", "Y1"))
ap.add_argument("--mark", type=int, nargs="*", default=[], help="particles to fill red")
ap.add_argument("--fscale", type=float, default=30.0, help="arrow length per unit load")
ap.add_argument("--titles", nargs="*", help="one title per panel")
ap.add_argument("--out", default="packing.png")
a = ap.parse_args()

topics = {"/sample", "/particles", "/membrane", "/contacts"}
rec = {t: [] for t in topics}
with open(a.recording, "rb") as f:
    reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
    try:
        for _, channel, _, m in reader.iter_decoded_messages(log_time_order=False):
            if channel.topic in topics:
                rec[channel.topic].append(m)
    except Exception as error:  # a truncated file: draw what was read
        print("stopped reading:", error)

sample = rec["/sample"][0]
offsets = np.array(sample.vertex_offset)
bx, by = np.array(sample.vertex_x), np.array(sample.vertex_y)


def nearest(messages, t):
    return min(messages, key=lambda m: abs(m.time - t)) if messages else None


fig, axes = plt.subplots(1, len(a.times), figsize=(5 * len(a.times), 5), squeeze=False)
for n, (ax, t) in enumerate(zip(axes[0], a.times)):
    p = nearest(rec["/particles"], t)
    for k in range(len(offsets) - 1):
        c, s = np.cos(p.angle[k]), np.sin(p.angle[k])
        vx, vy = bx[offsets[k]:offsets[k + 1]], by[offsets[k]:offsets[k + 1]]
        x, y = p.x[k] + c * vx - s * vy, p.y[k] + s * vx + c * vy
        marked = k in a.mark
        ax.fill(x, y, fc="tab:red" if marked else "0.92", ec="0.35", lw=0.7, alpha=0.7)
        if a.box is None or (a.box[0] <= p.x[k] <= a.box[1] and a.box[2] <= p.y[k] <= a.box[3]):
            ax.text(p.x[k], p.y[k], str(k), fontsize=7, ha="center", va="center")
    c = nearest(rec["/contacts"], t)
    if c is not None and abs(c.time - p.time) < 1e-6:
        for q in range(len(c.i)):
            i, j = c.i[q], c.j[q]
            ax.plot([p.x[i], p.x[j]], [p.y[i], p.y[j]], lw=max(0.3, 300 * abs(c.fn[q])),
                    color="tab:orange" if c.sliding[q] else "tab:green", alpha=0.8)
    m = nearest(rec["/membrane"], t)
    if m is not None and abs(m.time - p.time) < 1e-6:
        nodes = len(m.x)
        for s in range(nodes):
            e = (s + 1) % nodes
            colour = "tab:blue" if m.kind[s] == 1 else "tab:pink"
            ax.plot([m.x[s], m.x[e]], [m.y[s], m.y[e]], color=colour, lw=2.2)
            mx, my = 0.5 * (m.x[s] + m.x[e]), 0.5 * (m.y[s] + m.y[e])
            ax.arrow(mx, my, a.fscale * m.fx[s], a.fscale * m.fy[s], color=colour,
                     width=0.004, head_width=0.04, length_includes_head=True)
        ax.plot(m.x, m.y, "o", ms=2.2, color="k")
    title = a.titles[n] if a.titles and n < len(a.titles) else f"t = {p.time:.3f} t0"
    ax.set_title(title, fontsize=10)
    ax.set_aspect("equal")
    if a.box:
        ax.set_xlim(a.box[0], a.box[1])
        ax.set_ylim(a.box[2], a.box[3])
fig.tight_layout()
fig.savefig(a.out, dpi=90)
print("wrote", a.out)
