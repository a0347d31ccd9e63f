"""Batch evaluation throughput: `glovesim evaluate` on 1 and 2 local workers and on Ray, each
as a ratio to `glovesim run` over the same scenarios one after the other, in one run.

    python benchmarks/evaluate.py [--subjects 4] [--seed 1] [--repeats 3] [--workers 2] [--no-ray]

The grid: scenarios/ and scenarios/paper/ (reference angles and the paper's estimator, the
five grasps) x --subjects synthetic people, with seed --seed + repeat. Measured, in this
order, each repeat:
  baseline  `glovesim run`'s path (glovesim.sim.runner.run_scenario) on every cell's scenario
            in this process, one after the other: runs/s.
  local 1   evaluate(), workers = 1 (in this process; runs.csv and the summary written).
  local N   evaluate() on N worker processes (forkserver), started and warmed up before the
            clock starts: start-up excluded.
  ray N     evaluate() on a local Ray of N CPUs, started and warmed up the same way.
Each calibrates its synthetic subjects afresh (a new seed per repeat, the in-process cache
cleared), as a new `glovesim run` would. Printed: runs/s and the ratio to the baseline for
each, and the Ray overhead per run against local N (target: at most 10 % of a run): worker time
not spent inside a run (elapsed x workers - the runs' own wall_s) per run, Ray's minus the
local workers', as a share of a run's wall time; beside it the plain wall-time ratio, which on a
loaded machine also measures how much CPU the scheduler gives each backend's workers.
Measurements are interleaved, --repeats times, and the best of each is printed (the machine
may be shared; a load spike only slows a measurement down).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

from glovesim.backends import LocalBackend, RayBackend
from glovesim.evaluation import RUNS_FILE, build_grid, evaluate, read_runs
from glovesim.paths import SCENARIOS_DIR

BASELINE = "baseline: glovesim run, sequential"


def _load() -> str:
    try:
        return f"{os.getloadavg()[0]:.1f}"
    except OSError:
        return "?"


def _clear_caches() -> None:
    from glovesim.sources import _synthetic_calibration

    _synthetic_calibration.cache_clear()


def _baseline(grid) -> float:
    from glovesim.sim.runner import run_scenario

    _clear_caches()
    start = time.perf_counter()
    for cell in grid.cells:
        run_scenario(cell.scenario, log_fps=None, perturbation=cell.perturbation)
    return time.perf_counter() - start


def _timed(grid, backend, folder: Path) -> tuple[float, float]:
    """(wall time of the grid, the sum of its runs' own wall_s)."""
    _clear_caches()
    start = time.perf_counter()
    evaluate(grid, folder, backend=backend, progress=False)
    elapsed = time.perf_counter() - start
    _, rows = read_runs(folder / RUNS_FILE)
    return elapsed, sum(float(row["wall_s"]) for row in rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, default=4, help="synthetic people (default 4)")
    parser.add_argument("--seed", type=int, default=1, help="of the first repeat (default 1)")
    parser.add_argument("--workers", type=int, default=2, help="parallel workers (default 2)")
    parser.add_argument("--repeats", type=int, default=3, help="best of (default 3)")
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray measurement")
    args = parser.parse_args(argv)

    # One seed per repeat: warm workers keep their calibrations, and a repeat must not
    # profit from the one before.
    grids = [
        build_grid([SCENARIOS_DIR, SCENARIOS_DIR / "paper"], subjects=args.subjects, seeds=[seed])
        for seed in range(args.seed, args.seed + args.repeats)
    ]
    runs = len(grids[0])
    print(f"grid: {runs} runs (scenarios/ and scenarios/paper/, {args.subjects} subjects)")
    load_before = _load()
    names = [BASELINE, "evaluate, local, 1 worker", f"evaluate, local, {args.workers} workers"]
    ray_name = f"evaluate, ray, {args.workers} CPUs"
    use_ray = not args.no_ray
    if use_ray:
        try:
            import ray  # noqa: F401
        except ImportError:
            print("ray is not installed: its line is skipped (pip install 'glovesim[ray]')")
            use_ray = False
    times: dict[str, list[float]] = {name: [] for name in [*names, *([ray_name] * use_ray)]}
    # Per parallel backend and repeat: worker time not spent inside a run, per run; and the
    # mean wall time of a run (s).
    overheads: dict[str, list[float]] = {names[2]: [], ray_name: []}
    run_times: list[float] = []
    with contextlib.ExitStack() as stack, tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        one = stack.enter_context(LocalBackend(1))
        local = stack.enter_context(LocalBackend(args.workers))
        local.warm_up()
        ray_backend = None
        if use_ray:
            ray_backend = stack.enter_context(RayBackend(workers=args.workers))
            ray_backend.warm_up()
        # Interleaved repeats, best of each: the machine may be shared, and a load spike only
        # ever slows a measurement down.
        for repeat, grid in enumerate(grids):
            times[BASELINE].append(_baseline(grid))
            times[names[1]].append(_timed(grid, one, folder / f"one{repeat}")[0])
            for name, backend in ((names[2], local), (ray_name, ray_backend)):
                if backend is None:
                    continue
                elapsed, inside = _timed(grid, backend, folder / f"{backend.name}{repeat}")
                times[name].append(elapsed)
                overheads[name].append((elapsed * backend.parallelism - inside) / runs)
                run_times.append(inside / runs)
    best = {name: min(values) for name, values in times.items()}
    # Other processes' load (the machine may be shared) bounds what parallel workers can gain.
    print(f"load average {load_before} before, {_load()} after, on {os.cpu_count()} cores")
    base = best[BASELINE]
    width = max(len(name) for name in best)
    for name, seconds in best.items():
        print(
            f"  {name:<{width}}  {runs / seconds:6.2f} runs/s  {seconds:6.2f} s  "
            f"x{base / seconds:.2f} vs the baseline"
        )
    if use_ray:
        # Where other processes load the machine, how much CPU each worker gets differs by
        # backend (Ray's workers run in sessions of their own, which Linux's autogroup
        # scheduler shares out separately), so wall-time ratios mix the backends' overhead
        # with the scheduler's favour. The overhead proper: worker time not spent inside a
        # run, elapsed x workers - the runs' own wall_s, per run (the grid's tail, where a
        # worker waits for the last run, and the summary's writing included, alike for both).
        local_ms = 1000 * min(overheads[names[2]])
        ray_ms = 1000 * min(overheads[ray_name])
        run_ms = 1000 * min(run_times)
        extra = (ray_ms - local_ms) / run_ms
        verdict = "within" if extra <= 0.10 else "OVER"
        print(
            f"  worker time outside the runs, per run (best of {args.repeats}): local "
            f"{local_ms:.0f} ms, ray {ray_ms:.0f} ms; a run takes {run_ms:.0f} ms"
        )
        print(
            f"  Ray overhead per run beyond local workers (start-up excluded): "
            f"{100 * extra:+.1f} % of a run ({verdict} the 10 % target); wall-time ratio "
            f"ray / local {best[ray_name] / best[names[2]]:.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
