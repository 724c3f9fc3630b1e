"""Shared fixtures: the bundled N = 2000 packing and short tension configs
(3e-4 final strain, 2e6 steps per unit strain: 600 steps, well under a
second on two cores)."""

import copy
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
PACKING = ROOT / "examples" / "packing-2000.txt"


def short_config(packing=PACKING, **loading):
    """A short uniaxial tension run of the bundled cell, as a dict."""
    cfg = {
        "version": 1,
        "packing": {"file": str(packing)},
        "model": {"interaction_ratio": 1.5, "eps0": 1e-4, "epsf": 1e-3},
        "loading": {
            "preset": "uniaxial-tension",
            "final_strain": 3e-4,
            "steps_per_unit_strain": 2e6,
            "stop_fraction": 0.0,
        },
        "output": {"every": 20},
    }
    cfg["loading"].update(loading)
    return cfg


@pytest.fixture
def config():
    """A fresh short config dict (tests may edit it)."""
    return copy.deepcopy(short_config())


@pytest.fixture(scope="session")
def packing_path():
    """The bundled packing file."""
    assert PACKING.is_file(), PACKING
    return PACKING


def toml_text(cfg):
    """The TOML text of a two-level config dict (no TOML writer in the stdlib)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"{k} = {value(v)}" for k, v in cfg.items() if not isinstance(v, dict)]
    for section, table in cfg.items():
        if isinstance(table, dict):
            lines.append(f"[{section}]")
            lines.extend(f"{k} = {value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"
