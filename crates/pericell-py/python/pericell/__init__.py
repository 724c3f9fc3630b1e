"""pericell: calibration of bonded particle (DEM) models of quasi-brittle
materials with periodic cells.

The functions and classes come from the compiled module ``pericell._pericell``
(see ``__init__.pyi`` for their signatures and documentation)."""

from ._pericell import (
    SERIES_COLUMNS,
    Cell,
    ConfigError,
    Error,
    InputError,
    LockedError,
    Packing,
    ResourceError,
    Run,
    RunError,
    __version__,
    calibrate,
    elastic,
    elastic_inverse,
    inspect,
    pack,
    run,
    run_batch,
    study_elastic,
    study_envelope,
    study_orientation,
    study_packing,
    study_rate,
    study_size,
)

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
