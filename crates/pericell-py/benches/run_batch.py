"""Benchmark (not a test): `pericell.run_batch` of 8 runs of the bundled
N = 2000 cell in tension on 1 thread and on 2 threads.

The batch releases the GIL and runs on a rayon pool, so 2 threads should
finish in a little more than half the time of 1 on a 2-core machine; the
results are bitwise the same (checked). Prints both times and the speed-up.

    python crates/pericell-py/benches/run_batch.py [--runs 8] [--repeat 2]
"""

import argparse
import pathlib
import time

import numpy as np

import pericell

ROOT = pathlib.Path(__file__).resolve().parents[3]


def config(final_strain, rate):
    """Uniaxial tension of the bundled cell, to `final_strain`, no post-peak stop."""
    return {
        "version": 1,
        "packing": {"file": str(ROOT / "examples" / "packing-2000.txt")},
        "model": {"interaction_ratio": 1.5},
        "loading": {"final_strain": final_strain, "steps_per_unit_strain": rate, "stop_fraction": 0.0},
        "output": {"every": 50},
    }


def timed(cfg, samples, threads, repeat):
    """Wall and CPU seconds of the fastest of `repeat` batches, and its runs.
    CPU well below threads × wall means the machine was busy with other work."""
    best, runs = (float("inf"), 0.0), None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        runs = pericell.run_batch(cfg, samples, threads=threads)
        best = min(best, (time.perf_counter() - t, time.process_time() - c))
    return best, runs


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="runs per batch (default 8)")
    ap.add_argument("--final-strain", type=float, default=3e-4)
    ap.add_argument("--rate", type=float, default=1e7, help="steps per unit strain (default 1e7)")
    ap.add_argument("--repeat", type=int, default=2, help="batches per thread count; the fastest counts")
    a = ap.parse_args()
    cfg = config(a.final_strain, a.rate)
    samples = [{"model.eps0": e} for e in np.linspace(0.8e-4, 1.5e-4, a.runs)]
    pericell.run(cfg, samples[0], threads=1)  # warm up: page in the packing and the code
    t1, one = timed(cfg, samples, 1, a.repeat)
    t2, two = timed(cfg, samples, 2, a.repeat)
    for x, y in zip(one, two):
        assert np.array_equal(x.column("drive_stress"), y.column("drive_stress")), "thread-dependent result"
    steps = sum(r.summary["steps"] for r in one)
    bonds = one[0].summary["bonds"]
    print(f"run_batch of {a.runs} runs ({steps} steps in all, {bonds} bonds each, pericell {pericell.__version__})")
    print(f"threads=1  {t1[0]:7.2f} s  (CPU {t1[1]:.2f} s)")
    print(f"threads=2  {t2[0]:7.2f} s  (CPU {t2[1]:.2f} s)")
    print(f"speed-up   {t1[0] / t2[0]:7.2f}x  (results bitwise identical)")


if __name__ == "__main__":
    main()
