"""Hydra configs (installed as the package ``imuedge.conf``, read through ``pkg://imuedge.conf``)."""
