"""`run_batch` and `Cell`: parallel runs, order, determinism and failures."""

import math

import numpy as np
import pytest

import pericell
from conftest import PACKING, short_config

SAMPLES = [
    {"model.eps0": 0.8e-4, "model.epsf_ratio": 12},
    {"model.eps0": 1.0e-4, "model.epsf_ratio": 10},
    {"model.eps0": 1.3e-4, "model.epsf_ratio": 6},
    {"model.eps0": 1.6e-4, "model.epsf_ratio": 4},
]


def curves(runs):
    return [r.column("drive_stress") for r in runs]


def assert_same_runs(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for name in pericell.SERIES_COLUMNS:
            np.testing.assert_array_equal(x.series[name], y.series[name])
        assert x.peak_stress == y.peak_stress


def test_results_do_not_depend_on_threads_and_equal_single_runs(config):
    one = pericell.run_batch(config, SAMPLES, threads=1)
    two = pericell.run_batch(config, SAMPLES, threads=2)
    assert_same_runs(one, two)
    assert_same_runs(one, [pericell.run(config, o) for o in SAMPLES])
    peaks = [r.peak_stress for r in one]
    assert len(set(peaks)) == len(peaks), "every sample is its own run, in input order"
    assert peaks[0] < peaks[-1]


def test_a_list_of_configs_and_pairs(config):
    other = short_config(preset="uniaxial-compression")
    runs = pericell.run_batch([config, other])
    assert [r.summary["preset"] for r in runs] == ["uniaxial-tension", "uniaxial-compression"]
    paired = pericell.run_batch([config, other], [SAMPLES[0], SAMPLES[1]])
    assert_same_runs(paired, [pericell.run(config, SAMPLES[0]), pericell.run(other, SAMPLES[1])])
    shared = pericell.run_batch([config, other], {"model.eps0": 1.2e-4})
    assert all(r.summary["bonds"] == runs[0].summary["bonds"] for r in shared)
    with pytest.raises(ValueError):
        pericell.run_batch([config, other], SAMPLES)


def test_generated_packings_are_shared_or_not():
    gen = short_config()
    gen["packing"] = {"particles": 300, "seed": 5}
    runs = pericell.run_batch(gen, [{}, {"packing.seed": 6}, {"model.eps0": 1.1e-4}])
    assert runs[0].summary["bonds"] == runs[2].summary["bonds"]
    assert runs[0].summary["bonds"] != runs[1].summary["bonds"]


def test_at_gives_every_run_its_values_on_the_grid(config):
    grid = np.linspace(2e-5, 2.8e-4, 14)
    runs = pericell.run_batch(config, SAMPLES, at=grid, threads=2)
    table = np.array([r.at(grid) for r in runs])
    assert table.shape == (len(SAMPLES), len(grid))
    assert np.all(np.isfinite(table))
    single = pericell.run(config, SAMPLES[2], at=grid)
    np.testing.assert_array_equal(table[2], single.at(grid))


def test_strict_raises_the_first_failure_with_its_index(config):
    bad = SAMPLES[:1] + [{"model.epsf_ratio": 0.5}] + SAMPLES[1:2]
    with pytest.raises(pericell.ConfigError) as e:
        pericell.run_batch(config, bad)
    assert e.value.index == 1
    assert e.value.key == "model.epsf_ratio"


def test_strict_false_marks_failed_runs_and_keeps_the_others(config):
    bad = SAMPLES[:1] + [{"model.epsf_ratio": 0.5}, {"model.interaction_ratio": 0.5}] + SAMPLES[1:2]
    runs = pericell.run_batch(config, bad, strict=False, at=[1e-4, 2e-4])
    assert [r.ok for r in runs] == [True, False, False, True]
    failed = runs[1]
    assert "epsf_ratio" in failed.error and failed.error_kind == "config"
    assert failed.summary is None and failed.stop is None and not failed.quasi_static
    assert math.isnan(failed.peak_stress) and math.isnan(failed.peak_strain)
    assert np.all(np.isnan(failed.at([1e-4, 2e-4])))
    assert all(len(v) == 0 for v in failed.series.values())
    assert_same_runs([runs[0], runs[3]], pericell.run_batch(config, [SAMPLES[0], SAMPLES[1]]))


def test_a_run_that_fails_while_running_is_a_run_error(config):
    # a packing too small for the interaction ratio fails when bonded
    tiny = short_config()
    tiny["packing"] = {"particles": 100, "seed": 1}
    runs = pericell.run_batch(tiny, [{"model.interaction_ratio": 3.0}, {}], strict=False)
    assert not runs[0].ok and runs[0].error_kind == "model"
    with pytest.raises(pericell.RunError):
        pericell.run(tiny, {"model.interaction_ratio": 3.0})


def test_a_cell_bonds_once_and_runs_like_run(config):
    cell = pericell.Cell(PACKING, 1.5)
    assert cell.bonds > 10000 and cell.interaction_ratio == 1.5
    assert len(cell.packing) == 2000
    assert_same_runs([cell.run(config, SAMPLES[0])], [pericell.run(config, SAMPLES[0])])
    batch = cell.run_batch(SAMPLES, 2, config=config)
    assert_same_runs(batch, pericell.run_batch(config, SAMPLES, threads=1))
    # the config's [packing] is ignored
    elsewhere = short_config(packing="/no/such/file.txt")
    assert_same_runs([cell.run(elsewhere)], [pericell.run(config)])


def test_a_cell_without_config_uses_the_defaults_at_its_ratio():
    cell = pericell.Cell(pericell.Packing.read(PACKING), 1.2)
    short = {"loading.final_strain": 2e-4, "loading.steps_per_unit_strain": 1e6}
    r = cell.run(overrides=short)
    assert r.summary["bonds"] == cell.bonds
    runs = cell.run_batch([short, {**short, "model.eps0": 2e-4}], strict=False)
    assert all(r.ok for r in runs)


def test_a_cell_refuses_another_interaction_ratio(config):
    cell = pericell.Cell(PACKING, 1.2)
    with pytest.raises(pericell.RunError) as e:
        cell.run(config)
    assert "interaction_ratio" in str(e.value)
    runs = cell.run_batch([{}], config=config, strict=False)
    assert runs[0].error_kind == "model"
    with pytest.raises(pericell.RunError):
        pericell.Cell(PACKING, 0.5)


def test_the_gil_is_released_while_a_batch_runs(config):
    """Another Python thread keeps running during a batch (with the GIL held
    it would be stopped for the whole batch): counted, not timed."""
    import sys
    import threading

    started, done = threading.Event(), threading.Event()
    result = {}

    def work():
        started.set()
        result["runs"] = pericell.run_batch(config, SAMPLES, threads=2)
        done.set()

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # hand the GIL over at once when asked
    try:
        worker = threading.Thread(target=work)
        worker.start()
        started.wait()
        count = 0
        while not done.is_set():
            count += 1
        worker.join()
    finally:
        sys.setswitchinterval(old)
    assert len(result["runs"]) == len(SAMPLES)
    assert count > 100_000, count
