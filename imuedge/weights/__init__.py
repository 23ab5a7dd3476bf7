"""Trained weights shipped with the package (see :mod:`imuedge.zoo`)."""
