"""Simulated time: it advances only when the twin does something that takes time."""

from __future__ import annotations


class SimClock:
    """A monotonic simulated clock [s]; implements :class:`twin.interfaces.Clock`."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now_s(self) -> float:
        return self._t

    def advance(self, dt_s: float) -> float:
        """Advance by ``dt_s`` ≥ 0 seconds; returns the new time."""
        if dt_s < 0:
            raise ValueError(f"time cannot run backwards (dt_s = {dt_s})")
        self._t += float(dt_s)
        return self._t
