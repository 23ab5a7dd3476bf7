"""imuedge.threads: counting the cores other processes keep busy, and following them."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
import torch

from imuedge.threads import (
    CpuSample,
    ThreadFollower,
    check_threads,
    cpu_sample,
    free_cores,
    neighbour_cores,
    resolve_threads,
)


def test_free_cores_rounds_and_keeps_one():
    assert [free_cores(n, cores=2) for n in (0.0, 0.4, 0.6, 1.4, 2.0, 5.0)] == [2, 2, 1, 1, 1, 1]
    assert free_cores(1.0, cores=8) == 7


def test_neighbours_are_the_machine_busy_time_less_this_process():
    before, after = CpuSample(10.0, 100.0, 5.0), CpuSample(12.0, 103.0, 6.0)  # 2 s: 1.5 cores busy, 0.5 own
    assert neighbour_cores(before, after) == pytest.approx(1.0)
    assert neighbour_cores(before, CpuSample(12.0, 100.5, 6.0)) == 0.0  # own use above the machine's: clipped


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the counters are Linux's /proc/stat")
def test_a_busy_neighbour_process_is_counted():
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)  # let it start
        before = cpu_sample()
        time.sleep(0.5)
        assert neighbour_cores(before, cpu_sample()) > 0.5
    finally:
        burner.kill()
        burner.wait()


def test_settings_and_the_environment(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert check_threads("auto") is None and check_threads(3) == 3 and resolve_threads(2) == 2
    assert 1 <= resolve_threads("auto", probe_s=0.05) <= os.cpu_count()
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert resolve_threads("auto") == 1 and not ThreadFollower("auto").active
    for bad in (0, -1, 1.5, True, "two"):
        with pytest.raises(ValueError, match="^threads must be 'auto' or a whole number >= 1"):
            check_threads(bad)
    with pytest.raises(ValueError, match="^every must be"):
        ThreadFollower("auto", every=0)


def test_the_follower_sets_torch_threads_only_when_auto(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    previous = torch.get_num_threads()
    try:
        fixed = ThreadFollower(1, every=1)
        torch.set_num_threads(2)
        fixed.tick()
        fixed.tick()
        assert not fixed.active and fixed.threads is None and torch.get_num_threads() == 2
        follower = ThreadFollower("auto", every=2)
        follower.tick()  # first sample
        time.sleep(0.05)
        follower.tick()  # not a counting call (every 2)
        assert follower.threads is None
        follower.tick()
        assert follower.threads is not None and torch.get_num_threads() == follower.threads
    finally:
        torch.set_num_threads(previous)
