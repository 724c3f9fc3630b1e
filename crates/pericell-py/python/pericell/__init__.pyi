"""pericell: calibration of bonded particle (DEM) models of quasi-brittle
materials with periodic cells.

Configs are given as a dict nested like the TOML (``{"packing": {...},
"model": {...}, "loading": {...}}``), a path (``str`` or ``os.PathLike``) or
TOML text (a ``str`` holding a newline). A relative ``packing.file`` of a
dict or text config refers to the working folder, of a file config to the
file's folder. ``overrides`` are dotted keys to values
(``{"model.eps0": 1.2e-4}``), applied as ``pericell run --set`` is: before
the checks, so a bad value is reported with its key.

Every long call releases the GIL; ``threads`` picks the size of the rayon
pool it runs on (default: all cores). Results do not depend on it.
"""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "SERIES_COLUMNS",
    "Cell",
    "ConfigError",
    "Error",
    "InputError",
    "LockedError",
    "Packing",
    "ResourceError",
    "Run",
    "RunError",
    "__version__",
    "calibrate",
    "elastic",
    "elastic_inverse",
    "inspect",
    "pack",
    "run",
    "run_batch",
    "study_elastic",
    "study_envelope",
    "study_orientation",
    "study_packing",
    "study_rate",
    "study_size",
]

__version__: str
"""The version of pericell this module was built from."""

SERIES_COLUMNS: Tuple[str, ...]
"""Names of the recorded columns, as in ``series.csv`` (with units:
``drive_stress_Pa``, ``kinetic_J``, ``dt_s``, …)."""

_Config = Union[Mapping[str, Any], str, "os.PathLike[str]"]
"""A run config: a dict nested like the TOML, a path, or TOML text."""

_PackingLike = Union["Packing", str, "os.PathLike[str]"]
"""A ``Packing`` or the path of a YADE SpherePack text file."""

_Overrides = Mapping[str, Any]
"""Dotted config keys to values, applied as ``--set key=value``."""

_ArrayLike = Union[Sequence[float], npt.NDArray[np.float64]]

class Error(Exception):
    """Any error of pericell, with the one-line message the CLI prints.

    ``kind`` is ``config``, ``input``, ``io``, ``locked``, ``resources``,
    ``unstable``, ``model``, ``study`` or ``run``; ``key`` (a dotted config
    key), ``file`` and ``line`` say where, when the error names it (None
    otherwise); ``index`` is the position of the failed run in a batch.
    """

    kind: Optional[str]
    key: Optional[str]
    file: Optional[str]
    line: Optional[int]
    index: Optional[int]

class ConfigError(Error):
    """A config, an override or an argument is refused (kind ``config``)."""

class InputError(Error):
    """A packing or result file is malformed, or a file cannot be read or
    written (kinds ``input`` and ``io``)."""

class RunError(Error):
    """A run, a model, a study or a calibration failed (kinds ``unstable``,
    ``model``, ``study``, ``run``)."""

class ResourceError(Error):
    """A cell too large for pericell or for this machine (kind
    ``resources``)."""

class LockedError(Error):
    """The output folder is being written by another process (kind
    ``locked``)."""

@final
class Packing:
    """Spheres in a periodic cell."""

    def __new__(cls, positions: npt.ArrayLike, radii: npt.ArrayLike, cell: npt.ArrayLike) -> "Packing":
        """A packing from centres (N×3, m), radii (N,) and the cell (3×3: the
        rows of H, whose columns are the edge vectors). Centres outside the
        cell are wrapped in. Raises ``ValueError`` for wrong shapes and
        ``RunError`` for a singular cell or non-positive radii."""
    @staticmethod
    def read(path: Union[str, "os.PathLike[str]"]) -> "Packing":
        """Reads a YADE SpherePack text file; ``InputError`` names the file
        and line of a malformed one."""
    def write(self, path: Union[str, "os.PathLike[str]"]) -> None:
        """Writes YADE SpherePack text; a write/read round trip is bitwise
        exact."""
    @property
    def positions(self) -> npt.NDArray[np.float64]:
        """Sphere centres, N×3 float64 (m)."""
    @property
    def radii(self) -> npt.NDArray[np.float64]:
        """Radii, (N,) float64 (m)."""
    @property
    def cell(self) -> npt.NDArray[np.float64]:
        """The 3×3 rows of the cell matrix H (m)."""
    @property
    def packing_fraction(self) -> float:
        """Sphere volume over cell volume."""
    @property
    def mean_radius(self) -> float:
        """Mean radius (m)."""
    def len(self) -> int:
        """Number of spheres."""
    def __len__(self) -> int:
        """Number of spheres."""
    def __eq__(self, other: object, /) -> bool:
        """Same cell, centres and radii, bit for bit."""

@final
class Run:
    """The result of one run: its summary and its recorded series, or its
    failure (from ``run_batch(..., strict=False)``)."""

    @property
    def summary(self) -> Optional[Dict[str, Any]]:
        """The keys of ``summary.json`` (``peak_stress``, ``peak_strain``,
        ``dissipated_energy_density``, ``quasi_static``, ``at``, …); None
        for a failed run."""
    @property
    def series(self) -> Dict[str, npt.NDArray[np.float64]]:
        """The recorded rows (every ``output.every`` steps and the last),
        one 1-D float64 array per name of ``SERIES_COLUMNS``; empty arrays
        for a failed run."""
    def column(self, name: str) -> npt.NDArray[np.float64]:
        """One recorded column, named with or without its unit suffix
        (``drive_stress`` or ``drive_stress_Pa``); ``KeyError`` for an
        unknown name."""
    def at(self, strains: _ArrayLike, column: str = "drive_stress") -> npt.NDArray[np.float64]:
        """``column`` at the driving strains ``strains``, interpolated
        linearly between the recorded rows (between steps, when ``strains``
        are the ``at`` the run was given); NaN beyond the end of the run and
        everywhere for a failed run."""
    @property
    def peak_stress(self) -> float:
        """Peak driving stress (Pa); NaN for a failed run."""
    @property
    def peak_strain(self) -> float:
        """Driving strain at the peak; NaN for a failed run."""
    @property
    def quasi_static(self) -> bool:
        """Whether the run was quasi-static before its peak (False when it
        failed)."""
    @property
    def stop(self) -> Optional[str]:
        """Why it stopped: ``final-strain``, ``post-peak`` or ``max-steps``;
        None for a failed run."""
    @property
    def error(self) -> Optional[str]:
        """None, or the one-line message of a failed run."""
    @property
    def error_kind(self) -> Optional[str]:
        """None, or the kind of the failure (as ``Error.kind``)."""
    @property
    def ok(self) -> bool:
        """Whether the run finished."""

@final
class Cell:
    """A packing bonded once, to be loaded many times with other parameters
    and paths (a sampler's inner loop)."""

    def __new__(cls, packing: _PackingLike, interaction_ratio: float) -> "Cell":
        """Bonds ``packing`` at ``interaction_ratio``; ``RunError`` when no
        bond forms or the cell is too small."""
    def run(
        self,
        config: Optional[_Config] = None,
        overrides: Optional[_Overrides] = None,
        *,
        at: Optional[_ArrayLike] = None,
        threads: Optional[int] = None,
    ) -> Run:
        """Runs ``config`` on this cell, in memory. The config's
        ``[packing]`` is ignored and its ``model.interaction_ratio`` must be
        the cell's (``RunError`` otherwise); with ``config=None`` the
        defaults are used at the cell's ratio."""
    def run_batch(
        self,
        overrides_list: Sequence[_Overrides],
        threads: Optional[int] = None,
        at: Optional[_ArrayLike] = None,
        strict: bool = True,
        *,
        config: Optional[_Config] = None,
    ) -> List[Run]:
        """One run per dict of ``overrides_list`` on ``config`` (None: the
        defaults), in parallel on this cell; as ``run_batch``."""
    @property
    def packing(self) -> Packing:
        """The bonded packing."""
    @property
    def bonds(self) -> int:
        """Bonds of the network."""
    @property
    def interaction_ratio(self) -> float:
        """The interaction ratio it was bonded at."""

def pack(particles: int, seed: int = 1, radius: float = 1e-3, polydispersity: float = 0.0) -> Packing:
    """A dense random packing of ``particles`` spheres of mean radius
    ``radius`` (m; radii uniform in r(1 ± polydispersity)) in a periodic
    cube, as ``pericell pack``; the same for the same arguments whatever
    the threads."""

def inspect(packing: _PackingLike, interaction_ratio: float) -> Dict[str, Any]:
    """The bond network at ``interaction_ratio``, as ``pericell inspect
    --json``: ``particles``, ``bonds``, ``interaction_ratio``,
    ``coordination``, ``packing_fraction``, ``bond_volume_fraction``,
    ``fabric`` (3×3 array), ``fabric_anisotropy``, ``underbonded_particles``
    (count), ``underbonded_ids`` (array), ``cell`` (3×3), ``mean_radius``,
    ``direction_density`` (3×10: density of |n·e| for x, y, z)."""

def elastic(
    packing: _PackingLike,
    interaction_ratio: float,
    shear_ratio: float = 0.2,
    young_bond: float = 1e9,
) -> Dict[str, Any]:
    """The static elastic stiffness of the bonded packing for E_b =
    ``young_bond`` and G_b = ``shear_ratio`` · E_b (``pericell elastic``):
    ``stiffness`` (6×6 Voigt, Pa), ``E``, ``nu``, ``E_over_Eb`` (the
    nearest isotropic tensor), ``anisotropy``, ``bonds``, ``particles``,
    ``removed_particles``, ``residual`` and the arguments."""

def elastic_inverse(packing: _PackingLike, interaction_ratio: float, E: float, nu: float) -> Dict[str, Any]:
    """E_b and G_b giving the bonded packing Young's modulus ``E`` (Pa) and
    Poisson's ratio ``nu`` (``pericell elastic --target-E --target-nu``):
    ``young_bond``, ``shear_bond``, ``shear_ratio``, ``achieved_E``,
    ``achieved_nu``, ``nu_range`` (the ν this packing reaches),
    ``iterations``. A ν outside ``nu_range`` raises ``RunError``."""

def run(
    config: _Config,
    overrides: Optional[_Overrides] = None,
    *,
    at: Optional[_ArrayLike] = None,
    out: Optional[Union[str, "os.PathLike[str]"]] = None,
    threads: Optional[int] = None,
) -> Run:
    """Runs one config (``pericell run``). With ``out=None`` nothing is
    written; with a folder ``out`` the run writes the files ``pericell run
    --out`` writes (by ``[output] level``). ``at`` are driving strains at
    which the summary reports the state (``summary["at"]``). Errors raise
    ``ConfigError`` (with ``key``), ``InputError`` (with ``file`` and
    ``line``), ``RunError``, …"""

def run_batch(
    configs: Union[_Config, Sequence[_Config]],
    overrides: Optional[Union[_Overrides, Sequence[_Overrides]]] = None,
    *,
    threads: Optional[int] = None,
    at: Optional[_ArrayLike] = None,
    strict: bool = True,
) -> List[Run]:
    """Many runs in parallel, in memory (``pericell batch``): one per config
    of ``configs``, or one per dict of ``overrides`` on the one config (or
    pairwise). Runs share a bonded packing where their packings and
    interaction ratios agree. Results come in input order and are bitwise
    the same for any ``threads``. With ``strict`` the first failure (in
    input order) is raised, with its ``index``; with ``strict=False`` a
    failed run is a ``Run`` whose ``error`` is set and whose values are
    NaN."""

def study_orientation(
    config: _Config,
    out: Union[str, "os.PathLike[str]"],
    angles: Optional[_ArrayLike] = None,
    *,
    axis: Tuple[float, float, float] = (0.0, 0.0, 1.0),
    drop: Optional[float] = None,
    seeds: Optional[Sequence[int]] = None,
    overrides: Optional[_Overrides] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The orientation study (``pericell study orientation``) into ``out``:
    the path of ``config`` with the cell rotated about ``axis`` by each of
    ``angles`` (degrees; default 0, 7.5, …, 90), on the packing of each of
    ``seeds`` (``config`` must then generate its packing); returns
    ``orientation.json`` (``chosen``, ``significant``, ``angles``,
    ``results``, …). Resumes a folder it finished in part."""

def study_size(
    config: _Config,
    out: Union[str, "os.PathLike[str]"],
    particles: Sequence[int] = (500, 1000, 2000, 4000),
    *,
    radii: Optional[_ArrayLike] = None,
    stop_fraction: Optional[float] = None,
    overrides: Optional[_Overrides] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The size study (``pericell study size``): the path of ``config``
    (which must generate its packing) on cells of ``particles`` spheres and,
    at the first cell's edge, of the ``radii``; returns ``size.json``."""

def study_envelope(
    configs: Union[_Config, Sequence[_Config]],
    out: Union[str, "os.PathLike[str]"],
    paths: int = 16,
    *,
    tc_paths: int = 3,
    strength_ratio: float = 0.1,
    names: Optional[Sequence[str]] = None,
    stop_fraction: float = 0.9,
    min_final_strain: float = 1e-2,
    data: Optional[Union[str, "os.PathLike[str]"]] = None,
    overrides: Optional[_Overrides] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The plane-stress failure envelope (``pericell study envelope``):
    ``paths`` equally spaced proportional biaxial paths and ``tc_paths``
    more per tension–compression quadrant (placed for f_t/f_c =
    ``strength_ratio``) per parameter set (one per config, named by
    ``names``, the file stem or ``set-<k>``); ``data``, a CSV of measured
    failure points (``sigma1_over_fc,sigma2_over_fc`` or
    ``sigma1_MPa,sigma2_MPa``), is drawn over the envelopes and gets paths
    of its own; returns ``envelope.json``."""

def study_rate(
    config: _Config,
    out: Union[str, "os.PathLike[str]"],
    rates: _ArrayLike,
    *,
    overrides: Optional[_Overrides] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The loading-rate study (``pericell study rate``): the path of
    ``config`` at each of ``rates`` (steps per unit driving strain, ≥ 1000);
    returns ``rate.json``."""

def study_elastic(
    packing: _PackingLike,
    out: Union[str, "os.PathLike[str]"],
    *,
    interaction_ratios: Optional[_ArrayLike] = None,
    shear_ratios: Optional[_ArrayLike] = None,
    dynamic: Optional[_ArrayLike] = None,
    rotations: Optional[_ArrayLike] = None,
    axis: Tuple[float, float, float] = (1.0, 1.0, 1.0),
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The elastic study (``pericell study elastic``): E/E_b and ν against
    G_b/E_b (defaults I_r 1.2, 1.5; α 0, 0.1, 0.2, 0.5, 1; DEM at α 0.2)
    and the isotropy check over ``rotations`` about ``axis``; returns
    ``elastic.json``."""

def study_packing(
    out: Union[str, "os.PathLike[str]"],
    particles: Sequence[int] = (250, 500, 1000, 2000, 4000),
    *,
    seeds: int = 3,
    radius: float = 1e-3,
    polydispersity: float = 0.0,
    interaction_ratio: float = 1.5,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The packing study (``pericell study packing``): packings for every N
    and seed 1…``seeds``, their packing fractions and bond statistics;
    returns ``packing.json``."""

def calibrate(
    targets: _Config,
    out: Union[str, "os.PathLike[str]"],
    overrides: Optional[_Overrides] = None,
    *,
    resume: bool = False,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """Calibrates the six bond parameters to macroscopic targets (a targets
    dict, path or TOML text, as ``pericell calibrate``) into ``out``;
    returns the content of ``calibration.json`` (``parameters``, ``model``,
    ``achieved``, ``status``, …). ``resume`` continues an interrupted
    calibration from its log."""
