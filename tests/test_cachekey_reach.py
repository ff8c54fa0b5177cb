"""A cache key covers every module its computation runs: traced, not assumed.

Keys follow static imports and leave out the registered methods a computation does not use,
and the modules only another model setting runs (``CONDITIONAL_MODULES``: the echo QoS's
``dark.py``) (:mod:`aisac_teach.reproduce.cachekey`).  These tests run computations under a profiler that
records the module of every Python function called, and check that each one is covered by the
key of the result: a module that runs but is not in the key would let a stale result through.
"""

import sys
import tempfile

import pytest

import aisac_teach as at
from aisac_teach.beamforming import METHODS
from aisac_teach.reproduce import cachekey
from aisac_teach.reproduce import experiments as E
from aisac_teach.trajectory.rates import beamforming_rate


def _traced(fn, *args, **kwargs) -> set:
    """The ``aisac_teach`` modules whose Python functions ran during ``fn(*args, **kwargs)``."""
    seen = set()

    def profile(frame, event, arg):
        if event == "call":
            name = frame.f_globals.get("__name__", "")
            if name.startswith("aisac_teach"):
                seen.add(name)

    old = sys.getprofile()
    sys.setprofile(profile)
    try:
        fn(*args, **kwargs)
    finally:
        sys.setprofile(old)
    return seen


#: Modules that run but do not shape a result's numbers: the key machinery itself, the cache and
#: executor plumbing around a cell, progress bars (their results are keyed by what they call).
_PLUMBING = {"aisac_teach.reproduce.cachekey", "aisac_teach.reproduce.ratemap", "aisac_teach.reproduce.executor",
             "aisac_teach.reproduce.cells"}


def _scenario(ul_qos="echo", sensing_model="paper", Q=4, seed=7):
    params = at.SystemParams.paper(Q=Q, ul_qos=ul_qos, altitude_m=60.0, sensing_model=sensing_model)
    return at.Scenario.paper(seed=seed, params=params)


_ALG4_SHORT = {"outer_iter": 1, "w_iter": 1, "r_iter": 1}


@pytest.mark.parametrize("method, options", [("fast", {}), ("paper", _ALG4_SHORT)])
@pytest.mark.parametrize("psi", [0, 1])
@pytest.mark.parametrize("ul_qos", ["echo", "clean"])
def test_a_slot_runs_only_modules_its_rate_map_key_covers(method, options, psi, ul_qos):
    sc = _scenario(ul_qos)
    q = sc.position_of(10, 16)
    ran = _traced(at.optimize_beamforming, sc, q, psi, method=method, allow_infeasible=True, **options)
    ran |= _traced(beamforming_rate, sc, q, psi, method)
    covered = set(cachekey.code_modules(callables=(METHODS[method], beamforming_rate), params=sc.params))
    assert ran - _PLUMBING <= covered, sorted(ran - _PLUMBING - covered)


# slots where fast goes through every stage it has (phase 1, equal-power start, climbs, polishes):
# psi = 1 at the cells of the grid's corners and centre, under both sensing models, with the clean
# UL QoS; none may run a module that only the echo QoS runs
@pytest.mark.parametrize("sensing_model", ["paper", "radar"])
def test_the_clean_ul_qos_never_runs_the_echo_qos_modules(sensing_model):
    sc = _scenario("clean", sensing_model, Q=8, seed=3)
    n = sc.params.grid_n
    ran = set()
    for cell in ((0, 0), (n - 1, n - 1), (0, n - 1), (n // 2, n // 2)):
        ran |= _traced(at.optimize_beamforming, sc, sc.position_of(*cell), 1, method="fast", allow_infeasible=True)
    conditional = set(cachekey.CONDITIONAL_MODULES)
    assert not ran & conditional, sorted(ran & conditional)
    assert conditional.isdisjoint(cachekey.code_modules(callables=(METHODS["fast"],), params=sc.params))


def test_the_echo_qos_runs_the_echo_modules_and_its_keys_have_them():
    sc = _scenario("echo")
    ran = _traced(at.optimize_beamforming, sc, sc.position_of(10, 16), 1, method="fast", allow_infeasible=True)
    assert "aisac_teach.beamforming.dark" in ran  # the trace can see them: the test above can fail
    assert "aisac_teach.beamforming.dark" in cachekey.code_modules(callables=(METHODS["fast"],), params=sc.params)


def test_a_change_to_an_echo_module_keeps_the_clean_keys(monkeypatch):
    clean, echo = at.Scenario.paper(), _scenario("echo")
    keys = {name: at.rate_map_key(sc, 1, "fast") for name, sc in (("clean", clean), ("echo", echo))}
    real = cachekey.module_source
    monkeypatch.setattr(cachekey, "module_source",
                        lambda name: real(name) + ("\nEXTRA = 1\n" if name == "aisac_teach.beamforming.dark" else ""))
    assert at.rate_map_key(echo, 1, "fast") != keys["echo"]
    assert at.rate_map_key(clean, 1, "fast") == keys["clean"]


def test_the_methods_keys_leave_out_each_others_modules():
    fast = set(cachekey.code_modules(callables=(METHODS["fast"],)))
    paper = set(cachekey.code_modules(callables=(METHODS["paper"],)))
    assert "aisac_teach.beamforming.fast" in fast and "aisac_teach.beamforming.fast" not in paper
    assert "aisac_teach.beamforming.paper" in paper and "aisac_teach.beamforming.paper" not in fast
    assert {"aisac_teach.beamforming.steps", "aisac_teach.beamforming.dual"} <= fast & paper
    # the certified method starts from fast's point: it imports fast, so its key has it
    assert "aisac_teach.beamforming.fast" in set(cachekey.code_modules(callables=(METHODS["global"],)))


def test_an_import_of_a_method_outside_the_registry_brings_it_into_the_key(monkeypatch):
    real = cachekey.module_source

    def edited(name):
        src = real(name)
        return src + "\nfrom .fast import solve_fast as _uses_fast\n" if name == "aisac_teach.beamforming.sdr" else src

    monkeypatch.setattr(cachekey, "module_source", edited)
    assert "aisac_teach.beamforming.fast" in cachekey.code_modules(callables=(METHODS["paper"],))


@pytest.mark.parametrize("module", ["aisac_teach.beamforming.dark", "aisac_teach.beamforming.polish"])
def test_a_change_to_one_method_keeps_the_other_methods_keys(monkeypatch, module):
    sc = _scenario("echo")
    keys = {m: at.rate_map_key(sc, 1, m) for m in ("fast", "paper")}
    real = cachekey.module_source
    monkeypatch.setattr(cachekey, "module_source", lambda name: real(name) + ("\nEXTRA = 1\n" if name == module else ""))
    assert at.rate_map_key(sc, 1, "fast") != keys["fast"]  # the module is fast's
    assert at.rate_map_key(sc, 1, "paper") == keys["paper"]  # and not Alg. 4's


@pytest.mark.parametrize("figure", ["fig4", "fig6a", "fig8"])
def test_a_figure_runs_only_modules_its_figure_key_covers(figure):
    settings = E.Settings.tiny(drops=1)
    with E.Executor(jobs=1, cache_dir=tempfile.mkdtemp(prefix="aisac_reach_"), progress=False) as ex:
        ran = _traced(E.run_figure, figure, settings, ex)
    covered = set(cachekey.code_modules(callables=(METHODS[settings.method], METHODS["paper"]),
                                        packages=("aisac_teach.beamforming", "aisac_teach.trajectory"),
                                        modules=cachekey.MODEL_MODULES + E._FIGURE_MODULES,
                                        params=settings.base_params()))
    assert ran - _PLUMBING <= covered, sorted(ran - _PLUMBING - covered)
