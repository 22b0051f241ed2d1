"""tools/figure_from_recording.py runs on the golden recording (the N(φ) figure) and on a probe
recording (Fig. 6) and writes non-trivial PNGs."""

import subprocess
import sys

from conftest import ROOT

SCRIPT = ROOT / "tools" / "figure_from_recording.py"
PNG = b"\x89PNG\r\n\x1a\n"


def run(recording, figure, out):
    subprocess.run([sys.executable, str(SCRIPT), str(recording), "--figure", figure,
                    "--out", str(out)], check=True, capture_output=True)
    data = out.read_bytes()
    assert data.startswith(PNG)
    assert len(data) > 20_000, f"{out}: {len(data)} bytes, an empty figure?"


def test_fabric_figure(golden, tmp_path):
    run(golden, "fabric", tmp_path / "fabric.png")


def test_envelope_figure(probe_recording, tmp_path):
    run(probe_recording, "envelope", tmp_path / "fig6.png")
