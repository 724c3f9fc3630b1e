"""Packings, their files, `pack`, `inspect` and `elastic`."""

import numpy as np
import pytest

import pericell


def test_read_gives_float64_arrays_of_the_right_shapes(packing_path):
    p = pericell.Packing.read(packing_path)
    assert len(p) == p.len() == 2000
    assert p.positions.shape == (2000, 3) and p.positions.dtype == np.float64
    assert p.radii.shape == (2000,) and p.radii.dtype == np.float64
    assert p.cell.shape == (3, 3) and p.cell.dtype == np.float64
    assert p.packing_fraction == pytest.approx(0.633, abs=2e-3)
    volume = np.linalg.det(p.cell)
    assert p.packing_fraction == pytest.approx(np.sum(4 / 3 * np.pi * p.radii**3) / volume)


def test_write_read_round_trip_is_bitwise(tmp_path, packing_path):
    p = pericell.Packing.read(packing_path)
    out = tmp_path / "copy.txt"
    p.write(out)
    q = pericell.Packing.read(str(out))
    assert q == p
    np.testing.assert_array_equal(q.positions, p.positions)
    np.testing.assert_array_equal(q.radii, p.radii)
    np.testing.assert_array_equal(q.cell, p.cell)


def test_a_packing_from_arrays_equals_the_file(packing_path):
    p = pericell.Packing.read(packing_path)
    q = pericell.Packing(p.positions, p.radii, p.cell)
    assert q == p
    # lists are accepted too, and centres outside the cell are wrapped in
    shifted = p.positions + p.cell[:, 0]  # one edge vector (column of H) further
    r = pericell.Packing(shifted.tolist(), list(p.radii), p.cell.tolist())
    np.testing.assert_allclose(r.positions, p.positions, rtol=0, atol=1e-15)


def test_a_triclinic_cell_survives_the_round_trip(tmp_path):
    cell = np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]])
    p = pericell.Packing([[0.1, 0.2, 0.3], [0.6, 0.6, 0.6]], [0.05, 0.05], cell)
    p.write(tmp_path / "t.txt")
    q = pericell.Packing.read(tmp_path / "t.txt")
    np.testing.assert_array_equal(q.cell, cell)
    assert q == p


@pytest.mark.parametrize(
    "positions, radii, cell",
    [
        (np.zeros((2, 2)), [1.0, 1.0], np.eye(3)),
        (np.zeros((2, 3)), [1.0, 1.0], np.eye(2)),
    ],
)
def test_wrong_shapes_are_value_errors(positions, radii, cell):
    with pytest.raises(ValueError):
        pericell.Packing(positions, radii, cell)


def test_bad_values_are_pericell_errors():
    with pytest.raises(pericell.Error) as e:
        pericell.Packing([[0.5, 0.5, 0.5]], [-1.0], np.eye(3))
    assert "radius" in str(e.value)
    with pytest.raises(pericell.Error):
        pericell.Packing([[0.5, 0.5, 0.5]], [0.1], np.zeros((3, 3)))


def test_a_broken_packing_file_is_an_input_error_naming_file_and_line(tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("##PERIODIC:: 1 1 1\n0.1 0.1 0.1 0.01\n0.5 0.5 oops 0.01\n")
    with pytest.raises(pericell.InputError) as e:
        pericell.Packing.read(bad)
    err = e.value
    assert err.kind == "input"
    assert err.file == str(bad)
    assert err.line == 3
    assert str(bad) in str(err) and "3" in str(err)
    with pytest.raises(pericell.InputError) as e:
        pericell.Packing.read(tmp_path / "missing.txt")
    assert e.value.kind == "io"


def test_pack_is_deterministic_and_dense():
    a = pericell.pack(200, seed=3, radius=2e-3)
    b = pericell.pack(200, seed=3, radius=2e-3)
    c = pericell.pack(200, seed=4, radius=2e-3)
    assert a == b and a != c
    assert len(a) == 200
    assert a.mean_radius == pytest.approx(2e-3)
    assert 0.6 < a.packing_fraction < 0.66
    poly = pericell.pack(200, seed=3, polydispersity=0.3)
    assert poly.radii.min() >= 0.7e-3 * (1 - 1e-9) and poly.radii.max() <= 1.3e-3 * (1 + 1e-9)
    assert poly.radii.std() > 0


def test_pack_refuses_bad_arguments():
    with pytest.raises(pericell.Error):
        pericell.pack(200, polydispersity=0.9)


def test_inspect_reports_the_bond_network(packing_path):
    s = pericell.inspect(packing_path, 1.5)
    assert s["particles"] == 2000
    assert s["bonds"] > 10000
    assert s["coordination"] == pytest.approx(2 * s["bonds"] / s["particles"])
    assert s["fabric"].shape == (3, 3) and s["fabric"].dtype == np.float64
    assert np.trace(s["fabric"]) == pytest.approx(1.0)
    assert s["fabric_anisotropy"] < 0.02
    assert s["direction_density"].shape == (3, 10)
    assert s["underbonded_particles"] == len(s["underbonded_ids"])
    same = pericell.inspect(pericell.Packing.read(packing_path), 1.5)
    assert same["bonds"] == s["bonds"]
    assert pericell.inspect(packing_path, 1.2)["bonds"] < s["bonds"]


def test_elastic_matches_the_readme_table(packing_path):
    e = pericell.elastic(packing_path, 1.5, shear_ratio=0.2, young_bond=1e9)
    c = e["stiffness"]
    assert c.shape == (6, 6) and c.dtype == np.float64
    np.testing.assert_allclose(c, c.T, rtol=0, atol=1e-9 * np.abs(c).max())
    assert e["E_over_Eb"] == pytest.approx(1.5967, abs=1e-4)
    assert e["nu"] == pytest.approx(0.1915, abs=1e-4)
    assert e["E"] == pytest.approx(e["E_over_Eb"] * 1e9)
    twice = pericell.elastic(packing_path, 1.5, shear_ratio=0.2, young_bond=2e9)
    np.testing.assert_allclose(twice["stiffness"], 2 * c, rtol=1e-6, atol=1e-6 * np.abs(c).max())


def test_elastic_inverse_reaches_its_target(packing_path):
    r = pericell.elastic_inverse(packing_path, 1.5, E=30e9, nu=0.2)
    assert r["achieved_E"] == pytest.approx(30e9, rel=1e-3)
    assert r["achieved_nu"] == pytest.approx(0.2, abs=1e-3)
    assert r["shear_bond"] == pytest.approx(r["shear_ratio"] * r["young_bond"])
    lo, hi = r["nu_range"]
    assert lo < 0.2 < hi
    check = pericell.elastic(packing_path, 1.5, shear_ratio=r["shear_ratio"], young_bond=r["young_bond"])
    assert check["E"] == pytest.approx(30e9, rel=1e-3)
    with pytest.raises(pericell.Error) as e:
        pericell.elastic_inverse(packing_path, 1.5, E=30e9, nu=0.45)
    assert "0.45" in str(e.value)
