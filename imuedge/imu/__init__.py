"""IMU traces: the simulator of the synthetic data set, its presets, and hand-made traces.

Names are imported lazily, so the simulator's settings (:class:`IMUConfig`, numpy only) can be
checked by a console command before torch is loaded.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "imuedge.imu.presets": ["load_preset", "preset_names"],
    "imuedge.imu.simulator": ["IMUConfig", "simulate_trace", "trace_length"],
    "imuedge.imu.traces": ["constant_motion_trace"],
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'imuedge.imu' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
