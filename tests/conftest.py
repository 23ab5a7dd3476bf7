"""Shared fixtures: every device/dtype test runs on CPU float32 and float64, and on CUDA when present."""

from __future__ import annotations

import pytest
import torch

torch.set_num_threads(max(1, min(2, torch.get_num_threads())))

_DEVICES = [
    pytest.param("cpu", id="cpu"),
    pytest.param("cuda", id="cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")),
]


@pytest.fixture(params=_DEVICES)
def device(request) -> torch.device:
    return torch.device(request.param)


@pytest.fixture(params=[torch.float32, torch.float64], ids=["float32", "float64"])
def dtype(request) -> torch.dtype:
    return request.param


@pytest.fixture
def one_thread():
    """Run a test on one torch thread: for small tensors OpenMP hand-offs dominate, and on a busy
    2-core machine a second, spinning thread made such tests up to 10× slower."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)


@pytest.fixture(autouse=True)
def _private_delay_cache(tmp_path_factory, monkeypatch):
    """Configs store recovered delays under $IMUEDGE_CACHE (default .cache/imuedge in the working
    folder): each test gets its own, so no test reads a delay another one stored."""
    monkeypatch.setenv("IMUEDGE_CACHE", str(tmp_path_factory.mktemp("imuedge_cache")))
