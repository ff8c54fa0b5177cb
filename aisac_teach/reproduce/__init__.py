"""Experiments: disk rate maps, the figures of Section IV, the claims report and the command line.

The top layer of the package: it imports the model and the algorithms
(:mod:`aisac_teach.beamforming`, :mod:`aisac_teach.trajectory`), never the reverse.
Every map of cells (rate maps and the figures built on them) is filled by the one
resumable loop of :mod:`.cells`.
"""

__all__ = ["cachekey", "calibration", "cells", "claims", "cli", "executor", "experiments", "figures", "ratemap", "settings"]
