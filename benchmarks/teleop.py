"""Frame-to-actuator latency of live teleoperation, against the raw pty round trip.

Usage: python benchmarks/teleop.py [--frames 3000] [--rate 200] [--skip-faults]

An emulated DG5 runs in a child process (its own interpreter, as a real glove is its own
device) and logs, per frame, time.monotonic() just after the packet was written to the pty.
CLOCK_MONOTONIC is shared by both processes, so latencies are exact differences.

  baseline  "raw pty": the same bytes read with pyserial (select + read), timestamped on
            arrival, no decoding, no estimation, no simulation
  teleop    glovesim.teleop.run_teleop, headless: reader (resync, CRC, clock bookkeeping) ->
            paper estimator -> HandActuators writes data.ctrl; physics steps in real time;
            the time is taken right after ctrl is written
  faults    teleop under garbage=0.01, crc=0.01 and one disconnect: every frame that left the
            emulator intact must reach the actuators; recovery = port back -> first ctrl

Figures: median and p99 per pass, teleop / baseline as ratios; frames lost on the clean link.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import select
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _emulator_child(conn, rate: float, duration: float, faults: str, link: str | None) -> None:
    from glovesim.glove.emulator import Emulator, FaultSpec, synthetic_source

    emulator = Emulator(
        synthetic_source(100.0),
        rate_hz=rate,
        faults=FaultSpec.parse(faults),
        link=link,
        log_frames=True,
    )
    conn.send(emulator.open())
    conn.recv()  # go: the reader is about to open the port
    emulator.serve(duration)
    emulator.close()
    log = [(f.clock_ms, f.sent_at, f.kind) for f in emulator.log or []]
    conn.send((log, emulator.reconnected_at, emulator.stats.as_dict()))
    conn.close()


class EmulatorProcess:
    def __init__(self, rate: float, duration: float, faults: str = "", link: str | None = None):
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(
            target=_emulator_child, args=(child, rate, duration, faults, link), daemon=True
        )
        self.process.start()
        self.port = self.conn.recv()

    def go(self) -> None:
        self.conn.send("go")

    def result(self):
        log, reconnected, stats = self.conn.recv()
        self.process.join(timeout=10)
        return log, reconnected, stats


def _stats(latencies: np.ndarray) -> tuple[float, float]:
    return float(np.median(latencies)) * 1e3, float(np.quantile(latencies, 0.99)) * 1e3


def baseline(frames: int, rate: float) -> dict:
    import serial

    from glovesim.glove import dg5

    emu = EmulatorProcess(rate, frames / rate + 1.0)
    link = serial.Serial(emu.port, 115200, timeout=0)
    emu.go()
    link.write(dg5.encode_start(5))
    arrived: dict[int, float] = {}
    buffer = bytearray()
    end = time.monotonic() + frames / rate + 1.5
    while time.monotonic() < end:
        ready, _, _ = select.select([link.fileno()], [], [], 0.05)
        if not ready:
            continue
        try:
            data = link.read(4096)
        except serial.SerialException:
            break
        now = time.monotonic()
        buffer += data
        # clean link, mode 5: fixed 24-byte packets; the clock is bytes 6..9 (no CRC check)
        while len(buffer) >= 24:
            arrived.setdefault(int.from_bytes(buffer[6:10], "big"), now)
            del buffer[:24]
    link.close()
    log, _, _ = emu.result()
    sent = {c: t for c, t, k in log if k == "ok"}
    common = [c for c in sent if c in arrived]
    lat = np.array([arrived[c] - sent[c] for c in common])
    return {"sent": len(sent), "received": len(common), "latency": lat}


def _calibration(folder: Path) -> Path:
    cal = folder / "cal.csv"
    out = folder / "calib.json"
    for command in (
        ["synth", "-o", str(cal), "--average-subject", "--trials", "3"],
        ["calibrate", str(cal), "-o", str(out)],
    ):
        subprocess.run(
            [sys.executable, "-m", "glovesim", *command], check=True, capture_output=True
        )
    return out


def teleop(
    frames: int, rate: float, calibration: Path, faults: str = "", link: str | None = None
) -> dict:
    from glovesim.glove.serial_reader import ReaderSettings
    from glovesim.teleop import run_teleop

    duration = frames / rate
    emu = EmulatorProcess(rate, duration + 1.0, faults, link)
    reached: dict[int, float] = {}
    read_at: dict[int, float] = {}

    def on_ctrl(sample, t_ctrl: float) -> None:
        reached.setdefault(sample.frame.clock_ms, t_ctrl)
        read_at.setdefault(sample.frame.clock_ms, sample.host_time)

    emu.go()
    summary = run_teleop(
        emu.port,
        calibration,
        headless=True,
        duration=duration + 1.5,
        settings=ReaderSettings(mode=5, timeout_s=5.0),
        on_ctrl=on_ctrl,
    )
    log, reconnected, emu_stats = emu.result()
    sent = {c: t for c, t, k in log if k == "ok"}
    common = [c for c in sent if c in reached]
    lat = np.array([reached[c] - sent[c] for c in common])
    transport = np.array([read_at[c] - sent[c] for c in common])
    recovery = None
    if reconnected:
        after = [t for t in reached.values() if t > reconnected[0]]
        recovery = min(after) - reconnected[0] if after else None
    return {
        "sent": len(sent),
        "received": len(common),
        "latency": lat,
        "recovery": recovery,
        "transport": transport,
        "summary": summary,
        "emulator": emu_stats,
        "missing": sorted(set(sent) - set(reached))[:10],
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000)
    parser.add_argument("--rate", type=float, default=200.0)
    parser.add_argument("--skip-faults", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        calibration = _calibration(folder)
        print(f"{args.frames} frames at {args.rate:g} Hz, mode 5 (24-byte packets)")
        base = baseline(args.frames, args.rate)
        b_med, b_p99 = _stats(base["latency"])
        print(
            f"baseline raw pty round trip: median {b_med:.3f} ms, p99 {b_p99:.3f} ms "
            f"({base['received']}/{base['sent']} frames)"
        )
        tele = teleop(args.frames, args.rate, calibration)
        t_med, t_p99 = _stats(tele["latency"])
        lost = tele["sent"] - tele["received"]
        print(
            f"teleop frame -> ctrl written: median {t_med:.3f} ms, p99 {t_p99:.3f} ms "
            f"({tele['received']}/{tele['sent']} frames, lost {lost})"
        )
        print(f"ratio teleop / baseline: median {t_med / b_med:.2f}x, p99 {t_p99 / b_p99:.2f}x")
        # the same frames' pty leg, measured inside the teleop pass (same machine noise)
        x_med, x_p99 = _stats(tele["transport"])
        own = tele["latency"] - tele["transport"]
        o_med, o_p99 = _stats(own)
        print(
            f"  same pass, same frames: pty leg (bytes read) median {x_med:.3f} ms, p99 "
            f"{x_p99:.3f} ms; glovesim (decode, estimate, ctrl) median {o_med:.3f} ms, p99 "
            f"{o_p99:.3f} ms; ratio total / pty leg: median {t_med / x_med:.2f}x, "
            f"p99 {t_p99 / x_p99:.2f}x"
        )
        print(f"overhead over the pty: median {t_med - b_med:+.3f} ms, p99 {t_p99 - b_p99:+.3f} ms")
        print(
            f"targets: median < 1 ms {'met' if t_med < 1 else 'MISSED'}, p99 < 3 ms "
            f"{'met' if t_p99 < 3 else 'MISSED'}, zero lost {'met' if lost == 0 else 'MISSED'}"
        )
        if not args.skip_faults:
            at = 0.4 * args.frames / args.rate
            spec = f"garbage=0.01,crc=0.01,disconnect={at:.2f}@1.0,seed=1"
            faulty = teleop(args.frames, args.rate, calibration, spec, str(folder / "glove"))
            f_med, f_p99 = _stats(faulty["latency"])
            lost = faulty["sent"] - faulty["received"]
            e = faulty["emulator"]
            r = faulty["summary"].reader
            print(
                f"fault mix '{spec}': {e['garbage_bursts']} garbage bursts, "
                f"{e['crc_corrupted']} CRC-corrupted, {e['disconnects']} disconnect"
            )
            print(
                f"  valid frames delivered {faulty['received']}/{faulty['sent']} (lost {lost}"
                f"{', e.g. ' + str(faulty['missing']) if lost else ''}); reader: CRC errors "
                f"{r['crc_errors']}, skipped bytes {r['skipped_bytes']}, reconnects "
                f"{r['reconnects']}"
            )
            rec = faulty["recovery"]
            rec_text = "never" if rec is None else f"{rec * 1e3:.1f} ms"
            print(
                f"  recovery port back -> first ctrl: {rec_text} "
                f"({'met' if rec is not None and rec < 1 else 'MISSED'} < 1 s); "
                f"latency median {f_med:.3f} ms, p99 {f_p99:.3f} ms"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
