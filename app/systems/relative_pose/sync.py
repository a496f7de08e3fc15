"""Timestamp-based buffer pairing leader and follower frames of two streams (sliding window).

Frames arrive on two streams with their own timestamps (seconds, a shared clock). A pair is the
leader frame and the follower frame closest in time, no further apart than `window_s`; each frame
is used at most once. A pair is only *emitted* once no later frame can beat it: the other stream
has advanced beyond `t + window_s` (or `flush()` is called). Frames older than `max_age_s` behind
the newest timestamp on either stream are dropped unpaired (counted in `dropped`).
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass
from typing import Any

__all__ = ["Stamped", "SyncBuffer"]


@dataclass(frozen=True)
class Stamped:
    t: float
    item: Any


class SyncBuffer:
    def __init__(self, window_s: float = 0.05, max_age_s: float = 2.0, max_len: int = 256) -> None:
        if window_s <= 0:
            raise ValueError("window_s must be > 0")
        self.window_s, self.max_age_s = float(window_s), float(max_age_s)
        self._q: dict[str, deque[Stamped]] = {"leader": deque(maxlen=max_len), "follower": deque(maxlen=max_len)}
        self._latest = {"leader": float("-inf"), "follower": float("-inf")}
        self._lock = threading.Lock()
        self.dropped = 0

    def push(self, stream: str, t: float, item: Any) -> list[tuple[Stamped, Stamped]]:
        """Add a frame to `"leader"` or `"follower"`; returns the pairs that became final."""
        if stream not in self._q:
            raise ValueError(f"stream must be 'leader' or 'follower', not {stream!r}")
        with self._lock:
            q = self._q[stream]
            if q and t < q[-1].t:
                raise ValueError(f"{stream} timestamps must not go backwards ({t} < {q[-1].t})")
            q.append(Stamped(float(t), item))
            self._latest[stream] = max(self._latest[stream], float(t))
            return self._collect(final=False)

    def flush(self) -> list[tuple[Stamped, Stamped]]:
        """Pair whatever can still be paired, then clear the buffer."""
        with self._lock:
            out = self._collect(final=True)
            self.dropped += sum(len(q) for q in self._q.values())
            for q in self._q.values():
                q.clear()
            return out

    def pending(self) -> dict[str, int]:
        with self._lock:
            return {k: len(q) for k, q in self._q.items()}

    def _collect(self, final: bool) -> list[tuple[Stamped, Stamped]]:
        L, F = self._q["leader"], self._q["follower"]
        newest = max(self._latest.values())
        for q in (L, F):  # age out
            while q and q[0].t < newest - self.max_age_s:
                q.popleft()
                self.dropped += 1
        out: list[tuple[Stamped, Stamped]] = []
        w = self.window_s
        while L and F:
            a, b = L[0], F[0]
            if abs(a.t - b.t) <= w:
                # a's best follower: the closest in F; only decide when nothing later can be closer
                cand_f = min((f for f in F if abs(f.t - a.t) <= w), key=lambda f: abs(f.t - a.t))
                cand_l = min((ld for ld in L if abs(ld.t - cand_f.t) <= w), key=lambda ld: abs(ld.t - cand_f.t))
                settled = final or (self._latest["follower"] > a.t + w and self._latest["leader"] > cand_f.t + w)
                if not settled:
                    break
                if cand_l is a:
                    out.append((a, cand_f))
                    L.popleft()
                    F.remove(cand_f)
                    while F and F[0].t < a.t - w:  # followers before the pair can no longer pair
                        F.popleft()
                        self.dropped += 1
                else:  # a later leader frame is closer to that follower: a loses
                    L.popleft()
                    self.dropped += 1
            elif a.t < b.t:  # leader too old for any follower (followers are time-ordered)
                L.popleft()
                self.dropped += 1
            else:
                F.popleft()
                self.dropped += 1
        return out
