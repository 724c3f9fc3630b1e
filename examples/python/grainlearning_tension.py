"""Bayesian calibration of a bond law with GrainLearning, driving pericell
from Python.

Calibrates ε0 (``model.eps0``) and εf (``model.epsf``) of the damage law on
the bundled N = 2000 cell in uniaxial tension against a synthetic
stress–strain curve that pericell itself produced at known values
(ε0 = 1e-4, εf = 1e-3), with GrainLearning's iterative Bayesian filter
(``BayesianCalibration``, GrainLearning 2.0.5). Every iteration's samples
run as one ``pericell.run_batch`` on 2 threads, with the GIL released, on
the observation's strain grid (``at=``).

It prints, for each parameter, the truth, the posterior mean and standard
deviation and |truth − mean|/std, the wall time, and the time of one
``run_batch`` on 2 threads against the same runs as one-at-a-time
``pericell.run`` calls; it draws the last iteration's samples (coloured by
their posterior weight) with the truth into ``OUT/posterior.png``.

    pip install ./crates/pericell-py grainlearning seaborn
    python examples/python/grainlearning_tension.py                 # 16 samples × 3 iterations
    python examples/python/grainlearning_tension.py --samples 8 --iterations 2 --particles 300

GrainLearning is GPL-2.0: it is a dependency of this example only, not of
the ``pericell`` package. It needs numpy < 2 and, for its own figures
(``--gl-figures``), seaborn.
"""

import argparse
import os
import pathlib
import sys
import time

import numpy as np

import pericell

ROOT = pathlib.Path(__file__).resolve().parents[2]
TRUTH = {"eps0": 1e-4, "epsf": 1e-3}
# The prior box; εf > ε0 everywhere in it. The truth is not its centre.
PARAM_MIN = {"eps0": 5e-5, "epsf": 4e-4}
PARAM_MAX = {"eps0": 2.5e-4, "epsf": 2.4e-3}
# The observation grid: the driving stress at 40 strains 1e-5 … 4e-4.
GRID = np.linspace(1e-5, 4e-4, 40)


def base_config(packing):
    """Uniaxial tension of `packing` to just past the grid, at the rate
    `pericell calibrate` uses, without the post-peak stop (every sample
    covers the whole grid)."""
    return {
        "version": 1,
        "packing": {"file": str(packing)},
        "model": {"interaction_ratio": 1.5, "young_bond": 30e9, "shear_ratio": 0.2, "cohesion": 5e6},
        "loading": {
            "preset": "uniaxial-tension",
            "final_strain": 4.1e-4,
            "steps_per_unit_strain": 1e7,
            "stop_fraction": 0.0,
        },
        "output": {"every": 50},
    }


def overrides_of(names, samples):
    """One overrides dict per parameter sample (row of GrainLearning's table)."""
    return [{f"model.{n}": float(v) for n, v in zip(names, row)} for row in samples]


def curves(cfg, overrides, threads):
    """The driving stress (MPa) of each sample on GRID, shape (samples, 1, len(GRID)).
    A failed run (a sample pericell refuses) becomes a zero curve:
    GrainLearning needs numbers for every sample."""
    runs = pericell.run_batch(cfg, overrides, threads=threads, at=GRID, strict=False)
    out = np.array([r.at(GRID) / 1e6 for r in runs])
    for o, r in zip(overrides, runs):
        if not r.ok:
            print(f"warning: sample {o} failed: {r.error}", file=sys.stderr)
    return np.nan_to_num(out, nan=0.0)[:, None, :]


def packing_file(particles, out):
    """The bundled N = 2000 packing, or a generated one of `particles` spheres."""
    if particles in (0, 2000):
        return ROOT / "examples" / "packing-2000.txt"
    path = out / f"packing-{particles}.txt"
    pericell.pack(particles, seed=1, radius=1e-3).write(path)
    return path


def calibrate(cfg, samples, iterations, threads, gl_figures):
    """Runs GrainLearning's BayesianCalibration; returns it and the seconds of
    each iteration's run_batch."""
    from grainlearning import BayesianCalibration
    from grainlearning.dynamic_systems import DynamicSystem

    names = list(TRUTH)
    observed = pericell.run(cfg, {f"model.{n}": v for n, v in TRUTH.items()}, at=GRID, threads=threads)
    obs = (observed.at(GRID) / 1e6)[None, :]
    batch_seconds = []

    def callback(calib):
        t = time.perf_counter()
        data = curves(cfg, overrides_of(names, calib.system.param_data), threads)
        batch_seconds.append(time.perf_counter() - t)
        calib.system.set_sim_data(data)

    calib = BayesianCalibration.from_dict(
        {
            "num_iter": iterations,
            "callback": callback,
            "save_fig": 1 if gl_figures else -1,
            "system": {
                "system_type": DynamicSystem,
                "param_names": names,
                "param_min": [PARAM_MIN[n] for n in names],
                "param_max": [PARAM_MAX[n] for n in names],
                "num_samples": samples,
                "obs_data": obs,
                "ctrl_data": GRID,
                "obs_names": ["stress"],
                "ctrl_name": "strain",
                "sim_name": "pericell",
                "sigma_tol": 0.01,
            },
            "inference": {
                "Bayes_filter": {"ess_target": 0.3, "scale_cov_with_max": True},
                "sampling": {"max_num_components": 2, "covariance_type": "full", "n_init": 1, "random_state": 0},
            },
        }
    )
    calib.run()
    return calib, batch_seconds


def posterior(calib):
    """Per parameter: posterior mean and standard deviation (GrainLearning's
    weighted moments at the last strain point)."""
    mean = calib.system.estimated_params[-1]
    std = calib.system.estimated_params_cv[-1] * mean
    return {n: (float(m), float(s)) for n, m, s in zip(calib.system.param_names, mean, std)}


def one_at_a_time(cfg, overrides, threads):
    """Seconds to run `overrides` as single `pericell.run` calls (each on the
    whole pool)."""
    t = time.perf_counter()
    for o in overrides:
        pericell.run(cfg, o, at=GRID, threads=threads)
    return time.perf_counter() - t


def plot(calib, post, iterations, path):
    """The last iteration's samples coloured by weight, the posterior mean ± std
    and the truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = calib.system.param_data
    w = np.asarray(calib.inference.posterior)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    s = ax.scatter(x[:, 0], x[:, 1], c=w, s=30 + 400 * w / w.max(), cmap="viridis", edgecolors="k")
    fig.colorbar(s, ax=ax, label="posterior weight")
    (m0, s0), (m1, s1) = post["eps0"], post["epsf"]
    ax.errorbar([m0], [m1], xerr=[s0], yerr=[s1], fmt="o", color="tab:red", capsize=4, label="posterior mean ± std")
    ax.plot([TRUTH["eps0"]], [TRUTH["epsf"]], "*", ms=16, color="tab:orange", mec="k", label="truth")
    ax.set_xlabel("ε0 (model.eps0)")
    ax.set_ylabel("εf (model.epsf)")
    ax.set_title(f"GrainLearning posterior after {iterations} iterations of {len(x)} samples")
    ax.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description="Calibrate ε0, εf of a pericell cell with GrainLearning.")
    ap.add_argument("--samples", type=int, default=16, help="samples per iteration (default 16)")
    ap.add_argument("--iterations", type=int, default=3, help="iterations (default 3)")
    ap.add_argument("--particles", type=int, default=0, help="0: the bundled N = 2000 cell; else a generated cell")
    ap.add_argument("--threads", type=int, default=2, help="threads of each run_batch (default 2)")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/grainlearning"))
    ap.add_argument("--no-compare", action="store_true", help="skip the one-at-a-time timing")
    ap.add_argument("--gl-figures", action="store_true", help="also GrainLearning's own figures (needs seaborn)")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    cfg = base_config(packing_file(a.particles, a.out))
    here = os.getcwd()
    os.chdir(a.out)  # GrainLearning's own figures go to ./pericell/iter<k>/
    try:
        calib, batch_seconds = calibrate(cfg, a.samples, a.iterations, a.threads, a.gl_figures)
    finally:
        os.chdir(here)
    wall = time.perf_counter() - t0
    post = posterior(calib)
    png = a.out / "posterior.png"
    plot(calib, post, len(batch_seconds), png)

    print()
    print(f"{'parameter':<10} {'truth':>10} {'mean':>10} {'std':>10} {'|truth-mean|/std':>17}")
    result = {"params": {}, "wall": wall, "iterations": len(batch_seconds), "batch_seconds": batch_seconds}
    for name, (m, s) in post.items():
        z = abs(TRUTH[name] - m) / s if s > 0 else float("inf")
        result["params"][name] = {"truth": TRUTH[name], "mean": m, "std": s, "z": z}
        print(f"{name:<10} {TRUTH[name]:>10.4e} {m:>10.4e} {s:>10.4e} {z:>17.2f}")
    n_runs = a.samples * len(batch_seconds) + 1
    print(f"wall time  {wall:.1f} s for {n_runs} runs ({a.samples} samples × {len(batch_seconds)} iterations + the observation)")
    if not a.no_compare:
        last = overrides_of(calib.system.param_names, calib.system.param_data)
        t_batch = batch_seconds[-1]
        t_single = one_at_a_time(cfg, last, a.threads)
        result.update(batch=t_batch, single=t_single)
        print(
            f"one iteration ({len(last)} runs): run_batch on {a.threads} threads {t_batch:.2f} s, "
            f"one-at-a-time run calls {t_single:.2f} s (×{t_single / t_batch:.2f})"
        )
    print(f"posterior plot {png}")
    return result


if __name__ == "__main__":
    main()
