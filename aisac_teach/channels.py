"""Steering vectors and channels of the vertical ULA (eqs. (2) and (7) of the paper)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Scenario
from .params import SPEED_OF_LIGHT_MPS, _check_point

__all__ = ["Channels", "channels", "steering_vector", "elevation_angle", "reflection_coefficient", "SPEED_OF_LIGHT_MPS"]


def elevation_angle(altitude_m, horizontal_m):
    """AoD theta = arccos(H_c / d), d = sqrt(H_c^2 + r^2) (below eq. (2)).

    Returns (theta in rad, d in m), broadcast over ``horizontal_m``.
    """
    d = np.hypot(altitude_m, np.asarray(horizontal_m, dtype=float))
    return np.arccos(np.clip(altitude_m / d, -1.0, 1.0)), d


def steering_vector(theta, Q: int) -> np.ndarray:
    """Half-wavelength vertical ULA steering vector (eq. (2)).

    ``a(theta) = [1, e^{-j pi cos theta}, ..., e^{-j pi (Q-1) cos theta}]``.
    Vectorised: ``theta`` of shape S gives shape S + (Q,).

    A vertical array sees only cos(theta) = H_c / d, so two ground points at the
    same horizontal distance from the UAV have the same steering vector.
    """
    theta = np.asarray(theta, dtype=float)
    return np.exp(-1j * np.pi * np.cos(theta)[..., None] * np.arange(Q))


def reflection_coefficient(params, d_m) -> np.ndarray:
    """Magnitude alpha_j of the sensing channel G_j (eq. (7)) at slant distances ``d_m`` (metres).

    :meth:`aisac_teach.params.SystemParams.reflection_coefficient`, which holds both formulas
    (``"paper"``: ``sigma_j / (2 d_j)``; ``"radar"``: ``sqrt(sigma_j) lambda / ((4 pi)^(3/2) d_j^2)``),
    so that the link-budget guard of :class:`~aisac_teach.params.SystemParams` and the channels
    use the same one.
    """
    return params.reflection_coefficient(d_m)


@dataclass(frozen=True)
class Channels:
    """Channels of one UAV position.

    Attributes
    ----------
    h : (K, Q) complex
        UE channels h_k = sqrt(beta0 / d_k^2) a(theta_k), DL = UL (eq. (2)).
    G : (J, Q, Q) complex
        Sensing channels G_j = alpha_j b_j b_j^H e^{-j 2 pi f_c tau_j} (eq. (7)).
    b : (J, Q) complex
        Sensing steering vectors b(theta_j).
    alpha : (J,) float
        Reflection coefficients: sigma_j / (2 d_j) (``sensing_model="paper"``) or
        sqrt(sigma_j) lambda / ((4 pi)^(3/2) d_j^2) (``"radar"``), see :func:`reflection_coefficient`.
    theta_ue, d_ue_m, theta_sens, d_sens_m : angles (rad) and distances (m).
    """

    h: np.ndarray
    G: np.ndarray
    b: np.ndarray
    alpha: np.ndarray
    theta_ue: np.ndarray
    d_ue_m: np.ndarray
    theta_sens: np.ndarray
    d_sens_m: np.ndarray


def channels(scenario: Scenario, q) -> Channels:
    """UE and sensing channels with the UAV at horizontal position ``q`` (metres).

    Implements eq. (2) for h_k and eq. (7) for G_j, with tau_j = 2 d_j / c and
    alpha_j from :func:`reflection_coefficient` (``params.sensing_model``).

    Raises
    ------
    ValueError
        If ``scenario`` is not a :class:`Scenario`, or ``q`` is not a finite point inside
        the area (the check :class:`~aisac_teach.params.SystemParams` applies to q_I and q_F;
        every function taking a UAV position comes through here).
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    p = scenario.params
    q = _check_point("q", q, p.area_m)
    r_ue = np.linalg.norm(scenario.ue_positions - q, axis=1)
    r_sens = np.linalg.norm(scenario.sensing_positions - q, axis=1)
    theta_ue, d_ue = elevation_angle(p.altitude_m, r_ue)
    theta_s, d_s = elevation_angle(p.altitude_m, r_sens)
    a = steering_vector(theta_ue, p.Q)
    h = np.sqrt(p.beta0) / d_ue[:, None] * a
    b = steering_vector(theta_s, p.Q)
    alpha = reflection_coefficient(p, d_s)
    # Round-trip phase 2 pi f_c tau_j, reduced modulo one cycle before the exponential.
    cycles = np.mod(p.carrier_hz * 2.0 * d_s / SPEED_OF_LIGHT_MPS, 1.0)
    G = (alpha * np.exp(-2j * np.pi * cycles))[:, None, None] * b[:, :, None] * b[:, None, :].conj()
    return Channels(h=h, G=G, b=b, alpha=alpha, theta_ue=theta_ue, d_ue_m=d_ue, theta_sens=theta_s, d_sens_m=d_s)
