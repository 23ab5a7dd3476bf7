"""IMU traces: the simulator of the synthetic data set, its presets, and hand-made traces."""

from imuedge.imu.presets import load_preset, preset_names
from imuedge.imu.simulator import IMUConfig, simulate_trace, trace_length
from imuedge.imu.traces import constant_motion_trace

__all__ = ["IMUConfig", "constant_motion_trace", "load_preset", "preset_names", "simulate_trace", "trace_length"]
