"""A small version of examples/python/grainlearning_tension.py: GrainLearning
recovers ε0 and εf of a generated 300-particle cell from a synthetic curve.
Skipped when GrainLearning (GPL-2.0, an example-only dependency) is not
installed."""

import importlib.util
import pathlib

import pytest

pytest.importorskip("grainlearning", reason="GrainLearning is not installed (pip install grainlearning)")
pytest.importorskip("matplotlib", reason="matplotlib is not installed")

EXAMPLE = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "grainlearning_tension.py"


def load_example():
    spec = importlib.util.spec_from_file_location("grainlearning_tension", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_grainlearning_recovers_eps0_and_epsf(tmp_path, capsys):
    example = load_example()
    result = example.main(
        ["--samples", "8", "--iterations", "2", "--particles", "300", "--out", str(tmp_path), "--no-compare"]
    )
    printed = capsys.readouterr().out
    assert "|truth-mean|/std" in printed and "wall time" in printed
    assert (tmp_path / "posterior.png").stat().st_size > 1000
    for name, p in result["params"].items():
        assert p["std"] > 0, name
        # within 40 % of the truth (the prior box spans a factor 5–6)
        assert abs(p["mean"] - p["truth"]) < 0.4 * p["truth"], (name, p)
    assert result["iterations"] >= 1
