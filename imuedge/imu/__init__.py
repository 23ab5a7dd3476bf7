"""IMU traces: the simulator of the synthetic data set, its presets, and hand-made traces.

Names are imported lazily, so the simulator's settings (:class:`IMUConfig`, numpy only) can be
checked by a console command before torch is loaded.
"""

from __future__ import annotations

from imuedge._lazy import lazy_exports

_EXPORTS = {
    "imuedge.imu.presets": ["load_preset", "preset_names"],
    "imuedge.imu.simulator": [
        "IMUConfig",
        "delay_search_radius",
        "extend_measured_log",
        "simulate_trace",
        "trace_length",
    ],
    "imuedge.imu.traces": ["constant_motion_trace"],
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
