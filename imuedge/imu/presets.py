"""Named IMU scenarios: the YAML files of the Hydra group ``conf/imu`` (one source of truth)."""

from __future__ import annotations

from importlib import resources

from omegaconf import OmegaConf

from imuedge.imu.simulator import IMUConfig


def preset_names() -> list[str]:
    folder = resources.files("imuedge.conf") / "imu"
    return sorted(p.name[: -len(".yaml")] for p in folder.iterdir() if p.name.endswith(".yaml"))


def load_preset(name: str) -> IMUConfig:
    """The :class:`IMUConfig` of ``conf/imu/<name>.yaml``; an unknown name lists the valid ones."""
    names = preset_names()
    if name not in names:
        raise ValueError(f"imu preset must be one of {names}, got {name!r}")
    text = (resources.files("imuedge.conf") / "imu" / f"{name}.yaml").read_text()
    return IMUConfig.from_dict(OmegaConf.to_container(OmegaConf.create(text), resolve=True))
