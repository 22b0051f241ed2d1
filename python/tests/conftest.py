"""Fixtures of the Python package's tests: the golden recording, the polypack binary (for
`polypack analyze`'s analysis.json and for making small probe and failure recordings), and the
pure-Python MCAP reader that decodes the same files independently of the Rust one."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "recordings" / "small_biaxial.mcap"

# Small runs of the probe and failure protocols on the golden recording's 4 × 4 sample: every
# topic the golden file lacks (/probe, /failure) gets decoded and analysed too.
PROBE_SCENE = """
[sample]
nx = 4
ny = 4
seed = 7

[[stages]]
name = "compress"
kind = "isotropic"
pressure = 0.5
ramp_time = 0.1

[[stages]]
name = "shear"
kind = "axial"
sigma1 = 1.0
ramp_time = 0.1

[probe]
directions = 4
magnitude = 1e-3
ramp_time = 0.1
hold_time = 0.1
noise = true

[recording]
particles = "relaxed"
contacts = "relaxed"
membrane = "relaxed"
state = "relaxed"
checkpoint = "off"
"""

FAILURE_SCENE = """
[sample]
nx = 4
ny = 4
seed = 7

[failure]
pressures = [0.5]
tolerance = 0.25
q_over_p_max = 1.0

[recording]
particles = "off"
membrane = "off"
contacts = "off"
state = "relaxed"
checkpoint = "off"
"""


@pytest.fixture(scope="session")
def golden() -> Path:
    assert GOLDEN.is_file(), f"{GOLDEN} is missing: regenerate it with recordings/make.sh"
    return GOLDEN


@pytest.fixture(scope="session")
def polypack_bin() -> str:
    """`$POLYPACK_BIN`, else target/release/polypack, else `polypack` on PATH."""
    candidates = [os.environ.get("POLYPACK_BIN"),
                  os.path.join(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"),
                               "release", "polypack"),
                  shutil.which("polypack")]
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return str(c)
    pytest.fail("no polypack binary: build it with `cargo build --release` or set POLYPACK_BIN")


def _run_scene(polypack_bin: str, directory: Path, text: str) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    scene = directory / "scene.toml"
    scene.write_text(text)
    subprocess.run([polypack_bin, "--quiet", "run", str(scene), "--out", str(directory)],
                   check=True, stdout=subprocess.DEVNULL)
    return directory / "run.mcap"


@pytest.fixture(scope="session")
def probe_recording(polypack_bin, tmp_path_factory) -> Path:
    return _run_scene(polypack_bin, tmp_path_factory.mktemp("probe"), PROBE_SCENE)


@pytest.fixture(scope="session")
def failure_recording(polypack_bin, tmp_path_factory) -> Path:
    return _run_scene(polypack_bin, tmp_path_factory.mktemp("failure"), FAILURE_SCENE)


def decode_with_python_mcap(path: Path, stop_at_error: bool = False):
    """Every message of `path` decoded by the PyPI `mcap` + `mcap-protobuf-support` readers from
    the schema in the file: topic → [(log_time, message)], in file order. With `stop_at_error`,
    what was read before the reader raised (a truncated file)."""
    from mcap.reader import NonSeekingReader
    from mcap_protobuf.decoder import DecoderFactory

    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for _, channel, message, decoded in reader.iter_decoded_messages(
                    log_time_order=False):
                out.setdefault(channel.topic, []).append((message.log_time, decoded))
        except Exception:
            if not stop_at_error:
                raise
    return out
