"""Timers and cost counters the notebooks print (notebooks 01 and 02; any notebook timing its steps).

`Timer` records named steps (``with timer("encode"): ...``) and prints their wall-clock seconds; `best_time`
and `best_time_backward` take the best of a few calls (the first call of anything in torch pays warm-up costs);
`count_flops` counts the FLOPs of matrix products and convolutions with torch's ``FlopCounterMode``.
"""
from __future__ import annotations

import time
from contextlib import contextmanager

import torch
from torch.utils.flop_counter import FlopCounterMode


class Timer:
    """Wall-clock seconds of named steps, in the order they ran (notebook 02).

    ``with timer("encode"):`` times a block and prints ``encode: 1.2 s``; `summary` prints every step.
    """

    def __init__(self, verbose: bool = True, clock=time.perf_counter):
        self.steps: dict[str, float] = {}
        self.verbose, self._clock = verbose, clock

    @contextmanager
    def __call__(self, name: str):
        t0 = self._clock()
        try:
            yield self
        finally:
            self.steps[name] = self.steps.get(name, 0.0) + self._clock() - t0
            if self.verbose:
                print(f"[time] {name}: {self.steps[name]:.1f} s")

    @property
    def total(self) -> float:
        """Seconds of all steps together."""
        return float(sum(self.steps.values()))

    def summary(self) -> str:
        """One line per step and the total, e.g. for the end of a notebook."""
        width = max([len(k) for k in self.steps] + [5])
        lines = [f"{k:{width}s} {v:7.1f} s" for k, v in self.steps.items()]
        return "\n".join(lines + [f"{'total':{width}s} {self.total:7.1f} s"])


def best_time(fn, repeats: int = 3, clock=time.perf_counter):
    """``(output, seconds)``: the best wall time of ``repeats`` calls of ``fn()`` without autograd (notebook 01)."""
    best, out = float("inf"), None
    for _ in range(int(repeats)):
        t = clock()
        with torch.no_grad():
            out = fn()
        best = min(best, clock() - t)
    return out, best


def best_time_backward(fn, repeats: int = 3, clock=time.perf_counter):
    """``(output, seconds)``: the best wall time of ``repeats`` forward + backward passes of ``fn().sum()``.

    The output comes back detached (notebook 01, EdgeConv's two forms).
    """
    best, out = float("inf"), None
    for _ in range(int(repeats)):
        t = clock()
        out = fn()
        out.sum().backward()
        best = min(best, clock() - t)
    return out.detach(), best


def count_flops(fn) -> int:
    """FLOPs of the matrix products and convolutions in ``fn()``, counted by torch (notebook 01)."""
    with FlopCounterMode(display=False) as counter, torch.no_grad():
        fn()
    return int(counter.get_total_flops())
