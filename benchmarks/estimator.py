"""Speed of the paper's estimator against a plain implementation measured in the same run,
and of the population estimator against the paper's.

    python benchmarks/estimator.py [--frames 1000000] [--seed 0]

Streaming: per-frame latency of `estimate_frame` (median, p99). Batch: frames/s of `estimate`
over a million frames. Baseline: `paper_reference.plain_estimate`, the equations written as
loops over patterns and points. Runs on one core (BLAS threads pinned to 1 before numpy loads).
Targets (issue 2): streaming median <= 20 us, batch >= 1,000,000 frames/s, both >= 50x plain.
The population estimator (issue 10; the shipped prior, calibrated on the same set): calibration
< 1 s, streaming <= 20 us, batch >= 500,000 frames/s, printed as ratios against the paper's
estimator.
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from glovesim.calibration import fit_estimator  # noqa: E402
from glovesim.estimators.paper_reference import plain_estimate  # noqa: E402
from glovesim.subjects import ADL_GRASPS, REPRESENTATIVE_PATTERNS, make_subjects  # noqa: E402
from glovesim.synth import synthesize  # noqa: E402


def latencies_us(call, frames: np.ndarray) -> np.ndarray:
    out = np.empty(len(frames))
    clock = time.perf_counter_ns
    for k, frame in enumerate(frames):
        start = clock()
        call(frame)
        out[k] = (clock() - start) / 1000.0
    return out


def interleaved_latencies_us(
    stream: np.ndarray, first, second, second_per_block: int = 1000
) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame latencies [us] of two calls, each warmed up, then measured in 20 alternating
    blocks of 1000 frames so that both see the same machine load; `second` takes the first
    `second_per_block` frames of each block (a slow baseline needs fewer)."""
    latencies_us(first, stream[:2000])
    latencies_us(second, stream[: min(2000, second_per_block)])
    first_parts, second_parts = [], []
    for block in range(20):
        frames = stream[block * 1000 : (block + 1) * 1000]
        first_parts.append(latencies_us(first, frames))
        second_parts.append(latencies_us(second, frames[:second_per_block]))
    return np.concatenate(first_parts), np.concatenate(second_parts)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    subjects = make_subjects(1, args.seed)
    calibration = synthesize(subjects, REPRESENTATIVE_PATTERNS, 8, args.seed)
    estimator = fit_estimator(calibration)
    test = synthesize(subjects, ADL_GRASPS, 2, args.seed + 1)
    pool = test.sensors
    assert pool is not None
    rng = np.random.default_rng(args.seed)
    stream = pool[rng.integers(0, len(pool), 20_000)]
    batch = pool[rng.integers(0, len(pool), args.frames)]
    print(
        f"calibration: {len(estimator.patterns)} patterns x {estimator.settings.points} points, "
        f"{len(estimator.joint_names)} joints; frames drawn from {len(pool)} ADL-grasp samples"
    )

    fast, plain = interleaved_latencies_us(
        stream, estimator.estimate_frame, lambda f: plain_estimate(estimator, f[None]), 50
    )
    fast_median, fast_p99 = np.median(fast), np.percentile(fast, 99)
    plain_median, plain_p99 = np.median(plain), np.percentile(plain, 99)
    print("streaming, one frame per call:")
    print(f"  estimate_frame   median {fast_median:8.2f} us   p99 {fast_p99:8.2f} us")
    print(f"  plain reference  median {plain_median:8.2f} us   p99 {plain_p99:8.2f} us")
    print(
        f"  speed-up vs plain: {plain_median / fast_median:.0f}x (median), "
        f"{plain_p99 / fast_p99:.0f}x (p99); target <= 20 us and >= 50x"
    )

    estimator.estimate(batch[:10_000])
    sample = batch[:1000]
    start = time.perf_counter()
    plain_estimate(estimator, sample)
    plain_seconds = time.perf_counter() - start
    seconds = []
    for _ in range(3):  # the first pass also pays the page faults of its 170 MB of output
        start = time.perf_counter()
        estimator.estimate(batch)
        seconds.append(time.perf_counter() - start)
    fast_rate = len(batch) / float(np.median(seconds))
    first_rate = len(batch) / seconds[0]
    start = time.perf_counter()
    plain_estimate(estimator, sample)
    plain_rate = 2 * len(sample) / (plain_seconds + time.perf_counter() - start)
    print(f"batch, {len(batch):,} frames:")
    print(f"  estimate         {fast_rate:12,.0f} frames/s (median of 3; first {first_rate:,.0f})")
    print(
        f"  plain reference  {plain_rate:12,.0f} frames/s "
        f" (timed on 2 x {len(sample):,} frames, before and after)"
    )
    print(
        f"  speed-up vs plain: {fast_rate / plain_rate:.0f}x; target >= 1,000,000 frames/s, >= 50x"
    )

    population = fit_estimator(calibration, "population")
    timings = {"paper": [], "population": []}
    for _ in range(5):
        for method, spent in timings.items():
            start = time.perf_counter()
            fit_estimator(calibration, method)
            spent.append(time.perf_counter() - start)
    paper_fit = float(np.median(timings["paper"]))
    population_fit = float(np.median(timings["population"]))
    print(f"calibration on {len(calibration):,} samples (median of 5):")
    print(
        f"  population {population_fit * 1e3:8.1f} ms   paper {paper_fit * 1e3:8.1f} ms   "
        f"({population_fit / paper_fit:.2f}x); target < 1 s"
    )
    paper_all, population_all = interleaved_latencies_us(
        stream, estimator.estimate_frame, population.estimate_frame
    )
    paper_frame = float(np.median(paper_all))
    population_frame = float(np.median(population_all))
    print("population estimator (shipped prior), streaming:")
    print(
        f"  estimate_frame   median {population_frame:8.2f} us   p99 "
        f"{np.percentile(population_all, 99):8.2f} us"
    )
    print(
        f"  vs the paper's estimate_frame ({paper_frame:.2f} us): "
        f"{population_frame / paper_frame:.2f}x the time; target <= 20 us"
    )
    population.estimate(batch[:10_000])
    paper_seconds, population_seconds = [], []
    for _ in range(3):
        start = time.perf_counter()
        estimator.estimate(batch)
        paper_seconds.append(time.perf_counter() - start)
        start = time.perf_counter()
        population.estimate(batch)
        population_seconds.append(time.perf_counter() - start)
    paper_batch = len(batch) / float(np.median(paper_seconds))
    population_batch = len(batch) / float(np.median(population_seconds))
    print(f"population estimator, batch, {len(batch):,} frames:")
    print(f"  estimate         {population_batch:12,.0f} frames/s (median of 3)")
    print(
        f"  vs the paper's estimate ({paper_batch:,.0f} frames/s): "
        f"{population_batch / paper_batch:.2f}x; target >= 500,000 frames/s"
    )


if __name__ == "__main__":
    main()
