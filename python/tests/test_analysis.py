"""polypack.analyze is `polypack analyze`'s analysis.json, exactly, and the direct analysis
functions on rows give the numbers that analysis.json holds for the same states."""

import json
import subprocess

import numpy as np
import pytest

import polypack


def cli_analysis(polypack_bin, path, out):
    subprocess.run([polypack_bin, "--quiet", "analyze", "--no-figures", "--out", str(out),
                    str(path)], check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "analysis.json").read_text())


@pytest.mark.parametrize("which", ["golden", "probe_recording", "failure_recording"])
def test_analyze_equals_the_cli_json(which, request, polypack_bin, tmp_path):
    path = request.getfixturevalue(which)
    expected = cli_analysis(polypack_bin, path, tmp_path)
    got = polypack.analyze(str(path))
    assert got == expected
    # The text too: the same serializer, so the same bytes.
    assert polypack._polypack.analyze_json(str(path)) == (tmp_path / "analysis.json").read_text()


def test_state_functions_give_the_analysis_numbers(golden):
    a = polypack.analyze(str(golden))
    rec = polypack.open(golden)
    assert polypack.tiling_coordination(rec.sample) == a["n0"]
    by_step = {s["step"]: s for s in a["states"]}
    checked = 0
    for frame in rec.frames():
        s = by_step[frame.step]
        if frame.contacts is not None:
            assert polypack.fabric(frame.contacts, a["particles"]) == s["fabric"]
            n = s["fabric"]["coordination"]
            assert polypack.damage(a["n0"], frame.state["coordination"]) == s["damage"]
            if frame.particles is not None and frame.membrane is not None:
                sigma = polypack.love_stress(frame.particles, frame.contacts, frame.membrane)
                assert [sigma[1, 1], sigma[0, 0], sigma[0, 1]] == s["love_replayed"]
                checked += 1
            assert n >= 0
    assert checked >= 2
    relaxed = [f for f in rec.relaxed_states() if f.particles and f.membrane]
    increments = a["increments_between_states"]
    assert len(increments) == len(relaxed) - 1 >= 1
    for inc, (before, after) in zip(increments, zip(relaxed, relaxed[1:])):
        d1, d3 = polypack.strain_increment(before.membrane, before.particles, after.particles)
        assert (inc["from_step"], inc["to_step"]) == (before.step, after.step)
        assert (d1, d3) == (inc["d_eps1"], inc["d_eps3"])


def test_envelope_fits_from_probe_rows(probe_recording):
    a = polypack.analyze(str(probe_recording))
    rec = polypack.open(probe_recording)
    assert a["probe"] is not None
    assert polypack.envelope(rec.probe_states()) == a["probe"]


def test_failure_fit_from_trial_rows(failure_recording):
    a = polypack.analyze(str(failure_recording))
    rec = polypack.open(failure_recording)
    assert a["failure"] is not None
    assert polypack.failure_surface(rec["/failure"], a["k_n_mpa"]) == a["failure"]


def test_a_row_of_the_wrong_topic_is_refused(golden):
    rec = polypack.open(golden)
    with pytest.raises(KeyError, match="no field"):
        polypack.fabric(rec["/particles"].row(0), 16)
    assert np.isfinite(polypack.fabric(rec["/contacts"].row(0), 16)["coordination"])
