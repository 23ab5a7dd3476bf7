"""How many intra-op threads a command uses: as many as there are cores that nobody else is using.

PyTorch starts one OpenMP thread per core. On a machine whose cores are busy with other work
(another training, a data worker, a neighbour's job), a parallel region waits at every barrier for
its slowest thread, and a thread that has lost its core stalls the whole step: on 2 cores with
two busy neighbours a 2-thread training step was measured 1.7 × slower than a 1-thread one, and
2.3 × with three (``experiments/benchmarks/benchmark_threads.py``); with one, ``imuedge-deblur`` took 73 s on the
SHIELD burst with 2 threads and 35 s with 1. ``threads: auto`` (the default of ``imuedge-train``,
``imuedge-eval`` and ``imuedge-deblur``) counts the cores that other processes keep busy, from
``/proc/stat``, and uses the rest (at least one); :class:`ThreadFollower` counts again every few
training steps (:class:`imuedge.progress.ThreadPolicy` is its Lightning callback), evaluated images or
deblurred frames, so a neighbour that starts or stops later is followed. ``threads: N`` fixes the
count; an ``OMP_NUM_THREADS`` in the environment is honoured as if it were given.

The counters are Linux's; elsewhere ``auto`` falls back to the one-minute load average.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

from imuedge._checks import check_int


@dataclass(frozen=True)
class CpuSample:
    """Busy CPU seconds of the whole machine and of this process at one instant."""

    wall: float
    machine_busy: float | None  # None where /proc/stat is absent
    own: float


def _machine_busy_seconds() -> float | None:
    try:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
    except OSError:
        return None
    # cpu user nice system idle iowait irq softirq steal ...: everything but idle and iowait is busy.
    ticks = [int(value) for value in fields[1:]]
    busy = sum(ticks) - ticks[3] - (ticks[4] if len(ticks) > 4 else 0)
    return busy / os.sysconf("SC_CLK_TCK")


def cpu_sample() -> CpuSample:
    times = os.times()
    return CpuSample(time.monotonic(), _machine_busy_seconds(), times.user + times.system)


def neighbour_cores(before: CpuSample, after: CpuSample) -> float:
    """Cores kept busy by other processes between two samples (this process's own use removed)."""
    elapsed = after.wall - before.wall
    if before.machine_busy is None or after.machine_busy is None or elapsed <= 0:
        return max(0.0, os.getloadavg()[0] - 1.0)  # the load average counts this process too
    machine = (after.machine_busy - before.machine_busy) / elapsed
    own = (after.own - before.own) / elapsed
    return max(0.0, machine - own)


def free_cores(neighbours: float, cores: int | None = None) -> int:
    """Cores left by ``neighbours`` busy ones, rounded, between 1 and the machine's count.

    Examples:
        >>> free_cores(0.1, cores=2), free_cores(0.9, cores=2), free_cores(3.0, cores=2)
        (2, 1, 1)
    """
    cores = cores or os.cpu_count() or 1
    return max(1, min(cores, int(cores - neighbours + 0.5)))


def check_threads(setting: object) -> int | None:
    """``"auto"`` → ``None``; a whole number ≥ 1 → itself; anything else raises naming ``threads``."""
    if setting == "auto":
        return None
    if isinstance(setting, bool) or not isinstance(setting, int) or setting < 1:
        raise ValueError(f"threads must be 'auto' or a whole number >= 1, got {setting!r}")
    return setting


def _environment_threads() -> int | None:
    # OMP_NUM_THREADS as a count, or None when it is unset (or not a count).
    value = os.environ.get("OMP_NUM_THREADS", "")
    return int(value) if value.isdigit() and int(value) >= 1 else None


def resolve_threads(setting: object, probe_s: float = 0.25) -> int:
    """The thread count for ``setting`` (``"auto"`` or N; module docstring), measured now if ``auto``."""
    fixed = check_threads(setting)
    if fixed is not None:
        return fixed
    environment = _environment_threads()
    if environment is not None:
        return environment
    before = cpu_sample()
    time.sleep(probe_s)
    return free_cores(neighbour_cores(before, cpu_sample()))


def apply_threads(setting: object) -> int:
    """Resolve ``setting`` and give torch that many intra-op threads; returns the count."""
    import torch

    count = resolve_threads(setting)
    torch.set_num_threads(count)
    return count


class ThreadFollower:
    """Re-count the free cores every ``every`` calls of :meth:`tick` and give torch that many threads.

    Follows only ``threads: auto`` without ``OMP_NUM_THREADS`` (otherwise, and for ``setting=None``,
    which leaves torch's setting to the caller, :meth:`tick` does nothing); ``threads`` is the count it
    last chose. The interval between two counts is the
    measuring window, so a count costs no waiting.
    """

    def __init__(self, setting: object = "auto", every: int = 25):
        self.every = check_int("every", every, 1)
        self.active = setting is not None and check_threads(setting) is None and _environment_threads() is None
        self.threads: int | None = None
        self._calls = 0
        self._sample: CpuSample | None = None

    def tick(self) -> None:
        if not self.active:
            return
        self._calls += 1
        if (self._calls - 1) % self.every:
            return
        import torch

        now = cpu_sample()
        if self._sample is not None:
            self.threads = free_cores(neighbour_cores(self._sample, now))
            if self.threads != torch.get_num_threads():
                torch.set_num_threads(self.threads)
        self._sample = now
