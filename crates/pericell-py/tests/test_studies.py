"""The studies and the calibration: small versions, the folders they write and
their reports."""

import json

import pytest

import pericell
from conftest import PACKING, short_config


def test_rate_study_reports_every_rate(tmp_path, config):
    out = tmp_path / "rate"
    report = pericell.study_rate(config, out, [1e6, 2e6], threads=2)
    rates = [r["steps_per_unit_strain"] for r in report["results"]]
    assert rates == [1e6, 2e6]
    assert report["slowest"] == 2e6
    assert json.loads((out / "rate.json").read_text()) == report
    assert (out / "rate.csv").is_file()
    # resuming reads the members back
    assert pericell.study_rate(config, out, [1e6, 2e6]) == report


def test_orientation_study_runs_each_angle(tmp_path):
    cfg = short_config(final_strain=4e-4)
    report = pericell.study_orientation(cfg, tmp_path / "o", [0, 45])
    assert [r["angle"] for r in report["results"]] == [0, 45]
    assert all(r["summary"] is not None for r in report["results"])


def test_packing_study(tmp_path):
    report = pericell.study_packing(tmp_path / "p", [150, 200], seeds=1)
    assert [row["particles"] for row in report["rows"]] == [150, 200]
    assert all(0.6 < row["packing_fraction"] < 0.66 for row in report["rows"])


def test_elastic_study(tmp_path):
    small = pericell.pack(300, seed=2)
    report = pericell.study_elastic(
        small, tmp_path / "e", interaction_ratios=[1.5], shear_ratios=[0.2],
        dynamic=[], rotations=[0, 45],
    )
    methods = {row["method"] for row in report["rows"]}
    assert {"static", "affine", "isotropic"} <= methods
    assert len(report["isotropy"]) == 2


def test_envelope_study_names_its_sets(tmp_path):
    with pytest.raises(pericell.Error) as e:
        pericell.study_envelope(short_config(), tmp_path / "env", paths=2)
    assert e.value.kind == "study"
    with pytest.raises(pericell.ConfigError):
        pericell.study_envelope([short_config()], tmp_path / "env", names=["a", "b"])


def test_size_study_needs_a_generated_packing(tmp_path, config):
    with pytest.raises(pericell.Error) as e:
        pericell.study_size(config, tmp_path / "s")
    assert e.value.kind == "study" and "generates" in str(e.value)


def test_calibrate_refuses_bad_targets_naming_the_key(tmp_path):
    targets = {
        "version": 1,
        "targets": {
            "young": {"value": 30e9},
            "poisson": {"value": 0.2},
            "tensile_strength": {"value": 3e6},
            "compressive_strength": {"value": 30e6},
            "fracture_energy": {"value": 100},
        },
        "model": {"particles": 300},
    }
    with pytest.raises(pericell.ConfigError) as e:
        pericell.calibrate(targets, tmp_path / "c", {"targets.young.value": -1.0})
    assert "young" in str(e.value)


def test_a_locked_folder_is_refused(tmp_path, config):
    import subprocess
    import sys
    import textwrap

    out = tmp_path / "locked"
    holder = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(f"""
            import fcntl, os, sys, time
            os.makedirs({str(out)!r}, exist_ok=True)
            f = open(os.path.join({str(out)!r}, ".pericell.lock"), "a+")
            fcntl.flock(f, fcntl.LOCK_EX)
            f.seek(0); f.truncate(); f.write("another process"); f.flush()
            print("locked", flush=True)
            time.sleep(30)
        """)],
        stdout=subprocess.PIPE, text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(pericell.LockedError) as e:
            pericell.run(config, out=out)
        assert e.value.kind == "locked"
    finally:
        holder.kill()
        holder.wait()
