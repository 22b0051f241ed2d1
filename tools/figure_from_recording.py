#!/usr/bin/env python3
"""Draw one of the paper's figures from a recording with the polypack Python package.

    python tools/figure_from_recording.py REC.mcap --out fabric.png                # N(φ)
    python tools/figure_from_recording.py PROBE.mcap --figure envelope --out fig6.png

fabric:   the contact-normal distribution N(φ) of the last relaxed state that has contacts, with
          Eq. (14) (N(φ) = [N + (N0 − N) cos 2φ]/2π, N0 of the tiling) and the free fit
          a + b cos 2(φ − φ0), φ from the vertical: the fabric figure of Sec. IV C.
envelope: Fig. 6, the response envelope of a load–unload probe (Sec. III B): the stress
          increments dσ in the (dp, dq) plane and the strain responses dε (loaded) and their
          plastic part dε^p (unloaded) in the (dε_v, dε_γ) plane of Eq. (6).

Every number is the Rust analysis's (polypack.fabric, polypack.analyze), so the figure shows
what `polypack analyze` writes. Needs `pip install ./python matplotlib` (see docs/python.md).
"""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import polypack  # noqa: E402


def fabric_figure(path: str, out: str) -> None:
    rec = polypack.open(path, topics=["/sample", "/contacts", "/state"])
    n0 = polypack.tiling_coordination(rec.sample)
    particles = len(rec.sample["x"])
    frames = [f for f in rec.frames() if f.contacts is not None]
    relaxed = [f for f in frames if f.state["relaxed"]]
    if not frames:
        sys.exit(f"{path} has no /contacts frame: record contacts (recording.contacts)")
    frame = (relaxed or frames)[-1]
    fab = polypack.fabric(frame.contacts, particles)
    phi = np.array([b[0] for b in fab["bins"]])
    n_phi = np.array([b[1] for b in fab["bins"]])
    n = fab["coordination"]
    smooth = np.linspace(0.0, 2.0 * np.pi, 361)
    eq14 = (n + (n0 - n) * np.cos(2.0 * smooth)) / (2.0 * np.pi)
    free = fab["a"] + fab["b"] * np.cos(2.0 * (smooth - fab["phi0"]))

    fig = plt.figure(figsize=(5.5, 5.5))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")  # φ from the vertical (the σ1 axis)
    ax.set_theta_direction(-1)
    ax.plot(np.append(phi, phi[0]), np.append(n_phi, n_phi[0]), "o-", ms=3, label="histogram")
    ax.plot(smooth, eq14, "--", label="Eq. (14), N0 of the tiling")
    ax.plot(smooth, free, "-", label=f"a + b cos 2(φ − φ0), φ0 = {np.degrees(fab['phi0']):.1f}°")
    state = frame.state
    ax.set_title(f"N(φ) at t = {frame.time:.3g} t0, σ1 = {state['sigma1']:.3g}, "
                 f"σ3 = {state['sigma3']:.3g} (/k_n)\nN = {n:.3f}, N0 = {n0:.3f}, "
                 f"d = {polypack.damage(n0, n):.3f}", fontsize=9)
    ax.legend(loc="lower left", fontsize=7, bbox_to_anchor=(-0.1, -0.15))
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def envelope_figure(path: str, out: str) -> None:
    rec = polypack.open(path, topics=["/probe", "/sample"])
    rows = list(rec.probe_states())
    if not rows:
        sys.exit(f"{path} has no /probe topic: run a scene with a [probe] table")
    k_n = float(rec.sample["k_n_mpa"])
    loaded = {int(r["direction"]): r for r in rows if r["phase_name"] == "PROBE_PHASE_LOADED"}
    unloaded = {int(r["direction"]): r for r in rows if r["phase_name"] == "PROBE_PHASE_UNLOADED"}
    directions = sorted(k for k in loaded if loaded[k]["magnitude"] > 0)
    theta = np.array([loaded[k]["theta"] for k in directions])
    mag = np.array([loaded[k]["magnitude"] for k in directions]) * k_n
    d_sigma = np.column_stack([mag * np.cos(theta), mag * np.sin(theta)])

    def strain(by_direction):
        ks = [k for k in directions if k in by_direction]
        d1 = np.array([by_direction[k]["d_eps1"] for k in ks])
        d3 = np.array([by_direction[k]["d_eps3"] for k in ks])
        return np.column_stack([d1 + d3, d1 - d3])  # (dε_v, dε_γ), Eq. (6)

    total, plastic = strain(loaded), strain(unloaded)
    fits = polypack.envelope(rows)  # the Rust fits, as analysis.json's "probe"

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.8))
    for k in range(len(directions)):
        left.plot([0.0, d_sigma[k, 0]], [0.0, d_sigma[k, 1]], "k-", lw=0.6)
    left.plot(d_sigma[:, 0], d_sigma[:, 1], "ko", ms=3)
    left.set(xlabel="dp (MPa)", ylabel="dq (MPa)", title="stress increments (load paths)")
    left.set_aspect("equal", adjustable="datalim")
    left.ticklabel_format(style="sci", scilimits=(-2, 2))
    closed = lambda a: np.vstack([a, a[:1]]) if len(a) else a  # noqa: E731
    right.plot(*closed(total).T, "o-", ms=3, label="dε (loaded)")
    if len(plastic):
        right.plot(*closed(plastic).T, "s--", ms=3, label="dε^p (unloaded)")
    right.axhline(0, color="0.7", lw=0.5)
    right.axvline(0, color="0.7", lw=0.5)
    elastic = (fits.get("elastic") or {}).get("least_squares")
    plastic_fit = fits.get("plastic") or {}
    subtitle = ""
    if elastic:
        subtitle = (f"\nE = {elastic['e']:.4g} k_n, ν = {elastic['nu']:.3f}, "
                    f"α = {elastic['alpha']:.3f}")
    if plastic_fit.get("psi") is not None:
        subtitle += f"\nψ = {plastic_fit['psi']:.3f}, h = {plastic_fit['h']:.4g}"
    right.set(xlabel="dε_v", ylabel="dε_γ")
    right.set_title("strain response envelope" + subtitle, fontsize=9)
    right.set_aspect("equal", adjustable="datalim")
    right.legend(fontsize=8)
    fig.suptitle(f"Fig. 6: response envelope, {len(directions)} directions", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", help="a .mcap file written by `polypack run`")
    parser.add_argument("--figure", choices=["fabric", "envelope"], default="fabric")
    parser.add_argument("--out", default=None, help="the PNG to write (default: FIGURE.png)")
    args = parser.parse_args()
    out = args.out or f"{args.figure}.png"
    {"fabric": fabric_figure, "envelope": envelope_figure}[args.figure](args.recording, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
