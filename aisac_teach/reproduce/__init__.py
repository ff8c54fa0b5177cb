"""Experiments: disk rate maps, the figures of Section IV, the claims report and the command line.

The top layer of the package: it imports the model and the algorithms
(:mod:`aisac_teach.beamforming`, :mod:`aisac_teach.trajectory`), never the reverse.
"""

__all__ = ["calibration", "claims", "cli", "experiments", "figures", "ratemap"]
