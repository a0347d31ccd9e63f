"""Speed and memory of `glovesim estimate` on a 200 k-frame CSV against plain numpy, one run.

    python benchmarks/io.py [--subjects 10] [--repeats 3] [--keep DIR]

Setup (not timed): `glovesim synth` writes a calibration set and an ADL recording of about
200 k frames (10 subjects x 5 grasps x 20 trials), `glovesim calibrate` fits the paper's
estimator. Then, interleaved `--repeats` times so both see the same machine load:
- estimate: `glovesim estimate CALIB.json INPUT.csv -o OUT.csv`, a whole process (start-up,
  reading, estimating, writing): wall and CPU time, peak resident memory (/proc VmHWM);
- baseline: numpy alone, in this process: `np.loadtxt` of the input's numeric columns plus
  `np.savetxt` of an array with the estimate's rows and numeric columns at the estimate's
  precision (%.4f), i.e. reading that file and writing one of the same size.
Prints the medians and the ratio estimate / baseline of wall times (target: <= 2; CPU times
too, as a busy machine disturbs them less), and peak memory as a
multiple of the input file's size (target: <= 3), with the memory of a process that only
imports what `glovesim estimate` imports (interpreter, numpy, pyarrow) for reference.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


# Runs the command line's main() and then reports the process's peak resident memory, VmHWM:
# unlike ru_maxrss it is the exec'd process's own, not inherited from this (larger) parent.
_RUN = """
import sys
from glovesim.cli import main
status = main(sys.argv[1:]) if len(sys.argv) > 1 else 0
if len(sys.argv) == 1:
    import glovesim.cli.estimation, glovesim.calibration, pyarrow.csv
with open("/proc/self/status") as handle:
    peak = next(line for line in handle if line.startswith("VmHWM:"))
print("VmHWM", int(peak.split()[1]) / 1024)
sys.exit(status)
"""


def glovesim(*args: str) -> tuple[float, float, float]:
    """Run `glovesim ARGS` in a fresh process: (wall seconds, CPU seconds, peak resident memory
    in MB). Without ARGS: a process that imports what `glovesim estimate` does, reads nothing."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", _RUN, *args], env=env, capture_output=True, text=True
    )
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if done.returncode != 0:
        raise SystemExit(f"glovesim {' '.join(args)} failed: {done.stderr.strip()}")
    peak = float(done.stdout.strip().splitlines()[-1].split()[1])
    return seconds, cpu, peak


def numpy_baseline(input_csv: Path, output_csv: Path, out_columns: int) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of numpy reading the input and writing a same-sized file."""
    with open(input_csv, encoding="utf-8") as handle:
        header = handle.readline().strip().split(",")
    numeric = [i for i, name in enumerate(header) if name not in ("trial", "pattern")]
    start, cpu = time.perf_counter(), time.process_time()
    data = np.loadtxt(input_csv, delimiter=",", skiprows=1, usecols=numeric)
    out = np.repeat(data[:, :1], out_columns, axis=1) * 0.37 + 1.0 / 3.0
    np.savetxt(output_csv, out, fmt="%.4f", delimiter=",")
    return time.perf_counter() - start, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subjects", type=int, default=10, help="10: about 200 k frames")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--keep", metavar="DIR", help="write the files here and keep them")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(args.keep or scratch)
        folder.mkdir(parents=True, exist_ok=True)
        calibration_set, calibration = folder / "cal.csv", folder / "calib.json"
        recording, estimate = folder / "adl.csv", folder / "estimate.csv"
        glovesim("synth", "-o", str(calibration_set), "--subjects", "1", "--trials", "8")
        glovesim("calibrate", str(calibration_set), "-o", str(calibration))
        glovesim(
            "synth", "-o", str(recording), "--subjects", str(args.subjects), "--trials", "20",
            "--patterns", "adl",
        )  # fmt: skip
        with open(recording, encoding="utf-8") as handle:
            frames = sum(1 for _ in handle) - 1
        size_mb = recording.stat().st_size / 1e6

        estimate_s, estimate_cpu, estimate_mb, baseline_s, baseline_cpu = [], [], [], [], []
        out_columns = 0
        for _ in range(args.repeats):
            seconds, cpu, rss = glovesim(
                "estimate", str(calibration), str(recording), "-o", str(estimate)
            )
            estimate_s.append(seconds)
            estimate_cpu.append(cpu)
            estimate_mb.append(rss)
            if not out_columns:
                with open(estimate, encoding="utf-8") as handle:
                    out_columns = len(handle.readline().split(",")) - 2  # minus trial, pattern
            seconds, cpu = numpy_baseline(recording, folder / "numpy_out.csv", out_columns)
            baseline_s.append(seconds)
            baseline_cpu.append(cpu)
        _, _, idle_mb = glovesim()
        numpy_mb = (folder / "numpy_out.csv").stat().st_size / 1e6
        estimate_out_mb = estimate.stat().st_size / 1e6

    fast, base = float(np.median(estimate_s)), float(np.median(baseline_s))
    peak = float(np.max(estimate_mb))
    print(f"input: {frames:,} frames, {size_mb:.1f} MB; estimate output {estimate_out_mb:.1f} MB")
    print(f"glovesim estimate (whole process)    {fast:6.2f} s  (median of {args.repeats})")
    print(
        f"numpy loadtxt + savetxt (in-process) {base:6.2f} s  "
        f"(savetxt output {numpy_mb:.1f} MB, {out_columns} columns at %.4f)"
    )
    print(f"ratio estimate / numpy: {fast / base:.2f}  (target <= 2)")
    fast_cpu, base_cpu = float(np.median(estimate_cpu)), float(np.median(baseline_cpu))
    print(
        f"  CPU time, less sensitive to a busy machine: {fast_cpu:.2f} s / {base_cpu:.2f} s = "
        f"{fast_cpu / base_cpu:.2f}"
    )
    print(
        f"peak memory: {peak:.0f} MB = {peak / size_mb:.2f} x the input file (target <= 3); "
        f"a process that only imports glovesim, numpy and pyarrow: {idle_mb:.0f} MB, so the "
        f"data take {(peak - idle_mb) / size_mb:.2f} x"
    )


if __name__ == "__main__":
    main()
