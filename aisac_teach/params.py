"""System parameters of the UAV-enabled AISAC model (Section IV of the paper).

Every quantity carries its unit in its name (``_db``, ``_dbm``, ``_m``, ``_s``,
``_hz``, ``_mps``); the linear values the model uses are derived properties, so
there is one source of truth per quantity.  Parameters the paper does not print
are documented defaults (see :data:`PARAMETER_SOURCES` and the book's
assumptions chapter).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field

import numpy as np

__all__ = ["SystemParams", "PARAMETER_SOURCES", "MAX_PEAK_SNR_DB", "MAX_PEAK_ECHO_SNR_DB", "UL_QOS_READINGS", "SENSING_MODELS",
           "db_to_linear", "dbm_to_w"]

UL_QOS_READINGS = ("echo", "clean")
SPEED_OF_LIGHT_MPS = 299_792_458.0
#: Reflection coefficient alpha_j of eq. (7): "paper" as printed, sigma_j / (2 d_j);
#: "radar" the monostatic radar equation, sqrt(sigma_j) lambda / ((4 pi)^(3/2) d_j^2).
SENSING_MODELS = ("paper", "radar")

#: Altitude, UE seed, threshold reading and ``ul_qos`` picked by
#: :func:`aisac_teach.reproduce.calibration.calibrate_defaults`; see that function and the
#: assumptions chapter for the search that chose them.
CALIBRATED_ALTITUDE_M = 100.0
CALIBRATED_UE_SEED = 0
CALIBRATED_UL_QOS = "clean"
#: The communication thresholds "0.3 dB" read as the linear ratio 0.3.
CALIBRATED_COMM_SINR_MIN_DB = 10.0 * math.log10(0.3)


#: Largest peak SNR (dB) of a link that double precision still resolves: the SNR of the
#: stronger transmitter (P_max or p_k) at the closest possible distance, the altitude H_c:
#: ``max(pmax_dbm, ue_power_dbm) + beta0_db - 20 log10(altitude_m) - noise_dbm``.  Found by test
#: (tests/test_faults.py, book/faults.md): with the interference-plus-noise covariances in watts
#: the receivers solve systems of condition number ~ peak SNR; at 127 dB a few percent of the
#: cells came back NaN, at 117 dB none of 84 (6 x 6 grid and the UE positions, psi = 0 and 1,
#: altitudes 10 and 100 m).  The paper's setting has 67 dB.
MAX_PEAK_SNR_DB = 110.0

#: Largest peak echo SNR (dB): the sensing echo at the closest distance H_c,
#: ``pmax_dbm + 20 log10 alpha(altitude_m) - noise_dbm`` with alpha of eq. (7) under the
#: sensing model (:meth:`SystemParams.reflection_coefficient`; ``"paper"``: sigma_j / (2 d_j)).
#: Found by test like :data:`MAX_PEAK_SNR_DB`: at 161 dB (rcs = 1000) about one slot in ten came
#: back NaN, at 141 dB (rcs = 100) and 151 dB none.  The paper's setting has 101 dB.
MAX_PEAK_ECHO_SNR_DB = 145.0

#: alpha_j at the closest distance H_c under each sensing model, as the guard's message writes it.
_ALPHA_AT_H = {"paper": "rcs / (2 altitude_m)", "radar": "sqrt(rcs) (c / carrier_hz) / ((4 pi)^1.5 altitude_m^2)"}


def db_to_linear(value_db):
    """Power ratio in dB -> linear ratio."""
    return 10.0 ** (np.asarray(value_db, dtype=float) / 10.0)


def dbm_to_w(value_dbm):
    """Power in dBm -> watts."""
    return 10.0 ** ((np.asarray(value_dbm, dtype=float) - 30.0) / 10.0)


def _check_int(name, value, low, high=None):
    rng = f"[{low}, {high}]" if high is not None else f">= {low}"
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer in {rng}, got {value!r}")
    if value < low or (high is not None and value > high):
        raise ValueError(f"{name} must be an integer in {rng}, got {value!r}")


def _check_real(name, value, low=-math.inf, high=math.inf, low_open=False, high_open=False):
    # an infinite end is never in the range ("finite ... in (0.0, inf]" read as a contradiction)
    lo_b = "(" if low_open or low == -math.inf else "["
    hi_b = ")" if high_open or high == math.inf else "]"
    rng = f"{lo_b}{low}, {high}{hi_b}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite real number in {rng}, got {value!r}")
    too_low = value <= low if low_open else value < low
    too_high = value >= high if high_open else value > high
    if too_low or too_high:
        raise ValueError(f"{name} must be in {rng}, got {value!r}")


def _check_point(name, point, area_m) -> np.ndarray:
    """``point`` as a float array (2,) inside the square ``[0, area_m]^2``, else a ``ValueError`` naming ``name``.

    The one check of a horizontal position: :class:`SystemParams` (q_I, q_F, sensing
    locations) and every function that takes a UAV position ``q`` (through
    :func:`aisac_teach.channels.channels`) use it, so they reject the same points.
    """
    try:
        arr = np.asarray(point, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair of metres, got {point!r}") from None
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be an (x, y) pair of finite metres, got {point!r}")
    if np.any(arr < 0) or np.any(arr > area_m):
        raise ValueError(f"{name} must lie inside the area [0, {area_m}] x [0, {area_m}] m, got {point!r}")
    return arr


@dataclass(frozen=True)
class SystemParams:
    """All inputs of one AISAC scenario except the UE positions.

    Use :meth:`paper` for the paper's values with this kit's calibrated
    defaults, :meth:`literal` for the literal reading of the paper, and
    ``dataclasses.replace(p, Q=8)`` to change a field (it is re-validated).

    Raises
    ------
    ValueError
        If any field is outside its allowed range; the message names the field.
    """

    K: int = 6  #: number of single-antenna UEs
    Q: int = 12  #: antennas of the vertical ULA
    N: int = 20  #: time slots in the period T
    tau_s: float = 1.0  #: slot length tau = T / N
    area_m: float = 1000.0  #: side of the square ground area
    grid_n: int = 20  #: cells per side of the trajectory grid
    altitude_m: float = CALIBRATED_ALTITUDE_M  #: H_c, not given in the paper
    beta0_db: float = -40.0  #: channel power gain at 1 m
    ue_power_dbm: float = 25.0  #: p_k
    pmax_dbm: float = 37.0  #: P_max^uav
    noise_dbm: float = -110.0  #: sigma^2 for DL, UL and sensing
    rcs: float = 1.0  #: ``|sigma_j|``, radar cross-section of every sensing location
    sinr_dl_min_db: float = CALIBRATED_COMM_SINR_MIN_DB  #: gamma_th^DL
    sinr_ul_min_db: float = CALIBRATED_COMM_SINR_MIN_DB  #: gamma_th^UL
    sinr_sens_min_db: float = 3.0  #: gamma_th^Sens
    processing_gain_db: float = 10.0  #: G_p, not given in the paper
    carrier_hz: float = 2.4e9  #: f_c, not printed (beta_0 = -40 dB implies 2.39 GHz); lambda matters for 'radar'
    dl_fraction: float = 0.5  #: t^DL / tau
    echo_fraction: float = 0.5  #: t^UL,1 / (t^UL,1 + t^UL,2) when psi = 1
    vmax_mps: float = 50.0 * math.sqrt(2.0)  #: V_max: one cell per slot incl. diagonals
    q_start: tuple = (25.0, 525.0)  #: q_I
    q_end: tuple = (975.0, 525.0)  #: q_F
    sensing_locations: tuple = ((375.0, 175.0), (375.0, 725.0), (775.0, 275.0))
    ul_qos: str = CALIBRATED_UL_QOS  #: reading of (P1c) when psi = 1: "echo" or "clean"
    sensing_model: str = "paper"  #: alpha_j of eq. (7): "paper" (as printed) or "radar"

    def __post_init__(self):
        # Normalise point fields to tuples of floats so the dataclass stays hashable.
        for name in ("q_start", "q_end"):
            value = getattr(self, name)
            _check_point(name, value, self.area_m if _finite_positive(self.area_m) else math.inf)
            object.__setattr__(self, name, tuple(float(c) for c in value))
        locs = self.sensing_locations
        try:
            locs = tuple(locs)
        except TypeError:
            raise ValueError(f"sensing_locations must be a sequence of (x, y) pairs, got {locs!r}") from None
        if len(locs) < 1:
            raise ValueError("sensing_locations must hold at least one (x, y) pair (J >= 1)")
        area = self.area_m if _finite_positive(self.area_m) else math.inf
        for j, loc in enumerate(locs):
            _check_point(f"sensing_locations[{j}]", loc, area)
        object.__setattr__(self, "sensing_locations", tuple(tuple(float(c) for c in loc) for loc in locs))
        self._validate()
        # one value, one representation: np.int64(3) and 3, 100 and 100.0 give equal parameters, the same
        # rate-map key and JSON that the standard library writes
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type in ("int", int):
                object.__setattr__(self, f.name, int(value))
            elif f.type in ("float", float):
                object.__setattr__(self, f.name, float(value))

    def _validate(self):
        _check_int("K", self.K, 1, 64)
        _check_int("Q", self.Q, 1, 256)
        _check_int("N", self.N, 1, 10_000)
        _check_real("tau_s", self.tau_s, 0.0, math.inf, low_open=True)
        _check_real("area_m", self.area_m, 0.0, math.inf, low_open=True)
        _check_int("grid_n", self.grid_n, 1, 1000)
        _check_real("altitude_m", self.altitude_m, 0.0, math.inf, low_open=True)
        _check_real("beta0_db", self.beta0_db, -200.0, 0.0)
        _check_real("ue_power_dbm", self.ue_power_dbm, -100.0, 100.0)
        _check_real("pmax_dbm", self.pmax_dbm, -100.0, 100.0)
        _check_real("noise_dbm", self.noise_dbm, -250.0, 50.0)
        _check_real("rcs", self.rcs, 0.0, math.inf, low_open=True)
        _check_real("sinr_dl_min_db", self.sinr_dl_min_db, -100.0, 100.0)
        _check_real("sinr_ul_min_db", self.sinr_ul_min_db, -100.0, 100.0)
        _check_real("sinr_sens_min_db", self.sinr_sens_min_db, -100.0, 100.0)
        _check_real("processing_gain_db", self.processing_gain_db, -100.0, 100.0)
        _check_real("carrier_hz", self.carrier_hz, 0.0, math.inf, low_open=True)
        _check_real("dl_fraction", self.dl_fraction, 0.0, 1.0, low_open=True, high_open=True)
        _check_real("echo_fraction", self.echo_fraction, 0.0, 1.0)
        _check_real("vmax_mps", self.vmax_mps, 0.0, math.inf, low_open=True)
        for what, value in (("the period N tau_s", self.N * self.tau_s), ("the step vmax_mps tau_s", self.vmax_mps * self.tau_s)):
            if not math.isfinite(value):
                raise ValueError(f"tau_s = {self.tau_s!r} makes {what} infinite in double precision: give a smaller tau_s")
        if self.ul_qos not in UL_QOS_READINGS:
            raise ValueError(f"ul_qos must be one of {UL_QOS_READINGS}, got {self.ul_qos!r}")
        if not isinstance(self.sensing_model, str) or self.sensing_model not in SENSING_MODELS:
            raise ValueError(f"sensing_model must be one of {SENSING_MODELS}, got {self.sensing_model!r}")
        peak = self.peak_snr_db
        if peak > MAX_PEAK_SNR_DB:
            raise ValueError(
                f"link budget beyond double precision: peak SNR max(pmax_dbm, ue_power_dbm) + beta0_db "
                f"- 20 log10(altitude_m) - noise_dbm = {peak:.1f} dB must be <= {MAX_PEAK_SNR_DB:g} dB "
                f"(the receivers return NaN above it); raise noise_dbm or altitude_m, or lower the powers or beta0_db"
            )
        echo = self.peak_echo_snr_db
        if echo > MAX_PEAK_ECHO_SNR_DB:
            raise ValueError(
                f"link budget beyond double precision: peak echo SNR pmax_dbm + 20 log10({_ALPHA_AT_H[self.sensing_model]}) "
                f"- noise_dbm = {echo:.1f} dB must be <= {MAX_PEAK_ECHO_SNR_DB:g} dB (the receivers return NaN "
                "above it); lower rcs or pmax_dbm, or raise noise_dbm or altitude_m"
                + (" or carrier_hz" if self.sensing_model == "radar" else "")
            )

    # ----- constructors -------------------------------------------------
    @classmethod
    def paper(cls, **changes) -> "SystemParams":
        """The paper's Section IV values with this kit's calibrated defaults.

        Altitude, communication thresholds (0.3 read as a linear ratio) and
        ``ul_qos`` come from :func:`aisac_teach.reproduce.calibration.calibrate_defaults`.
        Keyword arguments replace fields.
        """
        return dataclasses.replace(cls(), **changes)

    @classmethod
    def literal(cls, **changes) -> "SystemParams":
        """The paper read literally: H_c = 100 m, thresholds 0.3 dB, ``ul_qos='echo'``."""
        return dataclasses.replace(
            cls(), altitude_m=100.0, sinr_dl_min_db=0.3, sinr_ul_min_db=0.3, ul_qos="echo", **changes
        )

    # ----- derived quantities -------------------------------------------
    @property
    def J(self) -> int:
        """Number of sensing locations."""
        return len(self.sensing_locations)

    @property
    def period_s(self) -> float:
        """Service period T = N tau."""
        return self.N * self.tau_s

    @property
    def cell_m(self) -> float:
        """Side of one grid cell."""
        return self.area_m / self.grid_n

    @property
    def peak_snr_db(self) -> float:
        """SNR (dB) of the stronger transmitter at the closest distance H_c; at most :data:`MAX_PEAK_SNR_DB`."""
        return max(self.pmax_dbm, self.ue_power_dbm) + self.beta0_db - 20.0 * math.log10(self.altitude_m) - self.noise_dbm

    @property
    def peak_echo_snr_db(self) -> float:
        """SNR (dB) of a sensing echo at the closest distance H_c under the sensing model; at most :data:`MAX_PEAK_ECHO_SNR_DB`."""
        alpha = float(self.reflection_coefficient(self.altitude_m))
        if alpha == 0.0:  # an rcs so small that alpha underflows: no echo to resolve
            return -math.inf
        return self.pmax_dbm + 20.0 * math.log10(alpha) - self.noise_dbm

    def reflection_coefficient(self, d_m) -> np.ndarray:
        """Magnitude alpha_j of the sensing channel G_j (eq. (7)) at slant distances ``d_m`` (metres).

        ``sensing_model`` picks the formula:

        * ``"paper"``: ``alpha_j = sigma_j / (2 d_j)``, as printed (no wavelength and
          no two-way path loss, so the echo is ~35 dB above a UE's channel);
        * ``"radar"``: the monostatic radar equation in amplitude,
          ``alpha_j = sqrt(sigma_j) lambda / ((4 pi)^(3/2) d_j^2)`` with ``lambda = c / f_c``:
          received power ``P G^2 lambda^2 sigma / ((4 pi)^3 d^4)`` for unit antenna gains.

        ``sigma_j`` is ``rcs`` (m^2 for the radar model).
        """
        d = np.asarray(d_m, dtype=float)
        if self.sensing_model == "radar":
            wavelength_m = SPEED_OF_LIGHT_MPS / self.carrier_hz
            return np.sqrt(self.rcs) * wavelength_m / ((4.0 * np.pi) ** 1.5 * d**2)
        if self.sensing_model == "paper":
            return self.rcs / (2.0 * d)
        raise ValueError(f"sensing_model must be 'paper' or 'radar', got {self.sensing_model!r}")

    @property
    def beta0(self) -> float:
        return float(db_to_linear(self.beta0_db))

    @property
    def ue_power_w(self) -> float:
        return float(dbm_to_w(self.ue_power_dbm))

    @property
    def pmax_w(self) -> float:
        return float(dbm_to_w(self.pmax_dbm))

    @property
    def noise_w(self) -> float:
        return float(dbm_to_w(self.noise_dbm))

    @property
    def sinr_dl_min(self) -> float:
        return float(db_to_linear(self.sinr_dl_min_db))

    @property
    def sinr_ul_min(self) -> float:
        return float(db_to_linear(self.sinr_ul_min_db))

    @property
    def sinr_sens_min(self) -> float:
        return float(db_to_linear(self.sinr_sens_min_db))

    @property
    def processing_gain(self) -> float:
        return float(db_to_linear(self.processing_gain_db))

    @property
    def max_step_m(self) -> float:
        """Largest horizontal move in one slot, V_max tau (constraint (Pf) without the square)."""
        return self.vmax_mps * self.tau_s

    def durations_s(self, psi: int) -> tuple[float, float, float]:
        """(t^DL, t^UL,1, t^UL,2) of a slot with sensing indicator ``psi`` (eq. (6)).

        With psi = 0 no echo overlaps the UL, so t^UL,1 = 0 and the whole UL
        stage is echo-free.
        """
        psi = _check_psi(psi)
        t_dl = self.dl_fraction * self.tau_s
        t_ul = self.tau_s - t_dl
        t_ul1 = self.echo_fraction * t_ul if psi else 0.0
        return t_dl, t_ul1, t_ul - t_ul1

    def rate_weights(self, psi: int) -> np.ndarray:
        """The factors t / (tau/2) in front of each log2 of eq. (6): (DL, UL1, UL2)."""
        return np.asarray(self.durations_s(psi)) / (self.tau_s / 2.0)


def _finite_positive(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _check_psi(psi) -> int:
    if isinstance(psi, (bool, np.bool_)):
        return int(psi)
    if isinstance(psi, numbers.Integral) and int(psi) in (0, 1):
        return int(psi)
    shown = repr(psi) if isinstance(psi, (numbers.Number, str, type(None))) else f"a {type(psi).__name__}"
    raise ValueError(f"psi must be 0 or 1, got {shown}")


#: For each field: (unit, source, why).  Rendered in the assumptions chapter.
PARAMETER_SOURCES = {
    "K": ("-", "paper", "6 UEs placed uniformly at random"),
    "Q": ("-", "paper", "12-antenna vertical ULA"),
    "N": ("-", "paper", "N = 20 slots"),
    "tau_s": ("s", "paper", "tau = 1 s, so T = 20 s"),
    "area_m": ("m", "paper", "1 km x 1 km area"),
    "grid_n": ("-", "paper", "20 x 20 grid (50 m cells)"),
    "altitude_m": ("m", "default (calibrated)", "H_c is not given; chosen so that start and end are feasible for psi in {0, 1} and most cells are"),
    "beta0_db": ("dB", "paper", "beta_0 = -40 dB at 1 m"),
    "ue_power_dbm": ("dBm", "paper", "p_k = 25 dBm"),
    "pmax_dbm": ("dBm", "paper", "P_max = 37 dBm"),
    "noise_dbm": ("dBm", "paper", "sigma^2 = -110 dBm for DL, UL and sensing"),
    "rcs": ("-", "paper", "sigma_j = 1 (with sensing_model='radar' read as the RCS in m^2)"),
    "sinr_dl_min_db": ("dB", "default (calibrated)", "printed as 0.3 dB; read as the linear ratio 0.3"),
    "sinr_ul_min_db": ("dB", "default (calibrated)", "printed as 0.3 dB; read as the linear ratio 0.3"),
    "sinr_sens_min_db": ("dB", "paper", "gamma_th^Sens = 3 dB"),
    "processing_gain_db": ("dB", "default", "G_p is not given"),
    "carrier_hz": ("Hz", "default", "f_c is not printed, but beta_0 = -40 dB is the free-space gain "
                   "(lambda / 4 pi)^2 at 1 m of f_c = 2.39 GHz; its phase cancels in every trace form, and with "
                   "sensing_model='radar' lambda = c / f_c sets the echo strength"),
    "dl_fraction": ("-", "default", "t^DL = tau/2"),
    "echo_fraction": ("-", "default", "with psi = 1, t^UL,1 = t^UL,2 = tau/4"),
    "vmax_mps": ("m/s", "default", "50 sqrt(2) m/s: one cell per slot including diagonals"),
    "q_start": ("m", "paper", "q_I = (25, 525)"),
    "q_end": ("m", "paper", "q_F = (975, 525)"),
    "sensing_locations": ("m", "paper", "(375, 175), (375, 725), (775, 275)"),
    "ul_qos": ("-", "default (calibrated)", "(P1c) with psi = 1: 'echo' constrains the echo-overlapped SINR, 'clean' only the echo-free one"),
    "sensing_model": ("-", "default", "alpha_j of eq. (7): 'paper' sigma_j / (2 d_j) as printed (no wavelength, no path loss; "
                      "best-case sensing SINR 10-132 dB over the default grid, so (P1a) never binds); 'radar' the monostatic radar equation "
                      "sqrt(sigma_j) lambda / ((4 pi)^(3/2) d_j^2), lambda = c / f_c"),
}
