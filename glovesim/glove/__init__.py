"""Everything that produces glove frames: the synthetic DG5 sensor model here; the DG5 codec,
the serial reader and the emulator live in sibling modules (imported on demand, so importing
this package never pulls in pyserial)."""

from __future__ import annotations

__all__: list[str] = []
