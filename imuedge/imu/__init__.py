"""IMU traces: hand-made ones for tests and demos (the simulator comes with the dataset)."""

from imuedge.imu.traces import constant_motion_trace

__all__ = ["constant_motion_trace"]
