"""The extension points: a toy scheme and a toy beamforming method through the registries, cache keys, layers.

A contributor adds a trajectory scheme with one function ``f(ctx) -> cells`` plus
``SCHEMES[name] = f`` and a beamforming method with one function
``f(prob, *, rng, **options) -> MethodOutput`` plus ``METHODS[name] = f``; the
checks, the rate maps and the cache keys then treat them like the built-ins.
"""

import ast
import importlib
import math
import pathlib
import sys
import textwrap

import numpy as np
import pytest

import aisac_teach as at
from aisac_teach import beamforming as bf
from aisac_teach import trajectory as trj
from aisac_teach.reproduce import cachekey
from aisac_teach.reproduce import ratemap as rm

PKG = pathlib.Path(at.__file__).parent


def small_scenario(grid_n=4, N=6, **changes):
    cell = 50.0
    p = at.SystemParams.paper(area_m=cell * grid_n, grid_n=grid_n, N=N, q_start=(25.0, 75.0),
                              q_end=(cell * grid_n - 25.0, 75.0), sensing_locations=((75.0, 75.0),), **changes)
    return at.Scenario(p, at.drop_ues(p, 0))


def table_rates(table):
    """rates(ix, iy, psi) from an array table[psi, ix, iy]."""
    return lambda ix, iy, psi: float(table[psi, ix, iy])


# ----------------------------------------------------------------------------
# trajectory schemes
# ----------------------------------------------------------------------------
def lowest_row_first(ctx):
    """Toy scheme: among the cells that still lead to q_F, take the one with the smallest (iy, ix)."""
    ctx.check_feasible()
    cells = [ctx.start]
    for t in range(ctx.N - 1):
        cells.append(min(ctx.candidates(cells[-1], t), key=lambda c: (c[1], c[0])))
    return cells


def brute_force_paths(sc):
    """Every grid path q_I -> q_F with one allowed move per slot (small grids only)."""
    moves = [tuple(m) for m in at.grid_moves(sc.params).tolist()]
    n, N = sc.params.grid_n, sc.params.N
    paths = [[sc.start_cell]]
    for _ in range(N - 1):
        paths = [p + [(p[-1][0] + dx, p[-1][1] + dy)] for p in paths for dx, dy in moves
                 if 0 <= p[-1][0] + dx < n and 0 <= p[-1][1] + dy < n]
    return [p for p in paths if p[-1] == sc.end_cell]


def test_a_registered_scheme_runs_through_plan_trajectory_like_the_builtins(monkeypatch):
    sc = small_scenario()
    rng = np.random.default_rng(3)
    table = rng.uniform(1.0, 2.0, size=(2, 4, 4))
    table[0, 1, 0] = -math.inf  # a hole the toy scheme must step around
    monkeypatch.setitem(trj.SCHEMES, "lowest", lowest_row_first)
    tr = at.plan_trajectory(sc, 0, "lowest", rates=table_rates(table))
    # by hand: start (0,1); (1,0) is infeasible so the lowest live cell of column 1 is (1,1) ... wait for q_F
    cells = tr.cells.tolist()
    assert cells[0] == [0, 1] and cells[-1] == [3, 1] and [1, 0] not in cells
    assert tr.scheme == "lowest"
    assert tr.average == pytest.approx(np.mean([table[0, x, y] for x, y in cells]))
    # the same function passed directly gives the same path, named after the function
    direct = at.plan_trajectory(sc, 0, lowest_row_first, rates=table_rates(table))
    assert direct.cells.tolist() == cells and direct.scheme == "lowest_row_first"
    # and no feasible path is better than dp, which is the exact optimum over all paths
    best = max(np.mean([table[0, x, y] for x, y in p]) for p in brute_force_paths(sc)
               if all(np.isfinite(table[0, x, y]) for x, y in p))
    assert at.plan_trajectory(sc, 0, "dp", rates=table_rates(table)).average == pytest.approx(best)
    assert tr.average <= best + 1e-12


def test_the_registry_is_what_plan_trajectory_reads():
    assert set(trj.SCHEMES) == {"optt1", "optt2", "fixst", "fixst_best", "dp"}
    assert all(callable(f) for f in trj.SCHEMES.values())
    with pytest.raises(ValueError, match="scheme must be one of"):
        at.plan_trajectory(small_scenario(), 0, "nonesuch", rates=lambda *a: 1.0)


@pytest.mark.parametrize(
    "path, match",
    [
        (lambda ctx: [ctx.start] * ctx.N, r"\(Pg\)"),  # never reaches q_F
        (lambda ctx: [ctx.start] + [ctx.end] * (ctx.N - 1), r"\(Pf\)"),  # jumps across the grid
        (lambda ctx: [ctx.start] * 2, "must return N = 6 cells"),  # too short
        (lambda ctx: [(0, 1), (1, 1), (2, 1), (9, 1), (3, 1), (3, 1)], "outside the 4 x 4 grid"),
        (lambda ctx: "not cells", "must return N = 6 cells"),
    ],
)
def test_a_scheme_that_breaks_the_constraints_is_a_clear_error(path, match):
    with pytest.raises(ValueError, match=match):
        at.plan_trajectory(small_scenario(), 0, path, rates=lambda *a: 1.0)


def test_a_scheme_through_an_infeasible_cell_is_refused():
    table = np.ones((2, 4, 4))
    table[0, 1, 1] = -math.inf
    straight = lambda ctx: [(0, 1), (1, 1), (2, 1), (3, 1), (3, 1), (3, 1)]  # noqa: E731
    with pytest.raises(ValueError, match=r"slot 2 \(psi = 0\) is at cell \(1, 1\)"):
        at.plan_trajectory(small_scenario(), 0, straight, rates=table_rates(table))


def test_search_context_is_public_and_shares_its_rate_cache():
    sc = small_scenario()
    calls = []

    def rates(ix, iy, psi):
        calls.append((ix, iy, psi))
        return 1.0 + ix + 0.1 * iy

    ctx = trj.SearchContext(sc, 1, rates)
    assert ctx.rate((2, 1), 3) == ctx.rate((2, 1), 4) == pytest.approx(3.1)
    assert calls == [(2, 1, 1)] and ctx.lookups == 1 and ctx.evaluations == 1
    assert ctx.alive(ctx.start, 0) and ctx.candidates(ctx.start, 0)
    assert set(ctx.candidates(ctx.start, 0)) <= set(ctx.neighbours(ctx.start))


# ----------------------------------------------------------------------------
# beamforming methods
# ----------------------------------------------------------------------------
def mrt_method(prob, *, rng, **options):
    """Toy method: equal-power MRT beams with the closed-form receivers (no optimisation)."""
    x = bf.update_receivers(prob, bf.initial_beams(prob, "mrt"))
    feasible = prob.state(x).feasible
    return bf.MethodOutput(x=x if feasible else None, closest=None if feasible else x,
                           history_nats=[prob.state(x).objective_nats], recovery="none: vectors")


def test_a_registered_method_runs_through_optimize_beamforming_and_rate_map(monkeypatch, tmp_path):
    monkeypatch.setitem(bf.METHODS, "mrt", mrt_method)
    sc = small_scenario(grid_n=3, N=3)
    q = sc.position_of(1, 1)
    res = at.optimize_beamforming(sc, q, 0, "mrt", allow_infeasible=True)
    assert res.method == "mrt" and res.recovery == "none: vectors"
    # the result is re-evaluated by the model, not taken from the method
    prob = bf.SlotProblem.at(sc, q, 0)
    beams = prob.to_beams(bf.update_receivers(prob, bf.initial_beams(prob, "mrt")))
    assert res.throughput == pytest.approx(at.evaluate(sc, q, beams, 0).throughput, rel=1e-12)
    # the rate map reads the same registry; a rerun reads the file whose name carries the method
    m = at.rate_map(sc, 0, "mrt", cache_dir=tmp_path, jobs=1, progress=False)
    expected = np.array([[rm.beamforming_rate(sc, sc.position_of(ix, iy), 0, "mrt") for iy in range(3)]
                         for ix in range(3)])
    assert np.array_equal(m, expected) and np.isfinite(m).any()
    assert rm.rate_map_path(sc, 0, "mrt", tmp_path).exists()
    assert "mrt" in rm.rate_map_path(sc, 0, "mrt", tmp_path).name
    # and the trajectory search over that map, or lazily through the method
    tr = at.plan_trajectory(sc, 0, "dp", rates=at.rates_from_maps({0: m}))
    lazy = at.plan_trajectory(sc, 0, "dp", rates=at.BeamformingRates(sc, method="mrt"))
    assert tr.cells.tolist() == lazy.cells.tolist() and lazy.average == pytest.approx(tr.average)


def test_unknown_methods_and_wrong_outputs_are_clear_errors(monkeypatch):
    sc = small_scenario(grid_n=3, N=3)
    with pytest.raises(ValueError, match="method must be one of"):
        at.optimize_beamforming(sc, sc.position_of(0, 0), 0, "nonesuch")
    with pytest.raises(ValueError, match="method must be one of"):
        at.rate_map(sc, 0, "nonesuch", cache_dir=None, progress=False)
    monkeypatch.setitem(bf.METHODS, "tuple", lambda prob, *, rng, **o: (None, [], None))
    with pytest.raises(ValueError, match="must return a MethodOutput"):
        at.optimize_beamforming(sc, sc.position_of(0, 0), 0, "tuple")


def test_builtin_methods_share_one_signature():
    import inspect

    for name, fn in bf.METHODS.items():
        sig = inspect.signature(fn)
        params = list(sig.parameters.values())
        assert params[0].kind is inspect.Parameter.POSITIONAL_OR_KEYWORD, name
        assert sig.parameters["rng"].kind is inspect.Parameter.KEYWORD_ONLY, name
        assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params[1:]), name


# ----------------------------------------------------------------------------
# cache keys follow the code
# ----------------------------------------------------------------------------
def test_changing_the_code_of_a_beamforming_module_changes_the_key(monkeypatch):
    sc = small_scenario()
    key = rm.rate_map_key(sc, 0, "fast")
    assert rm.rate_map_key(sc, 0, "fast") == key  # deterministic
    real = cachekey.module_source

    def edited(name, suffix):
        def source(mod):
            src = real(mod)
            return src + suffix if mod == name else src
        return source

    # a code change in a module the method runs misses the cache ...
    for name in ("aisac_teach.beamforming.steps", "aisac_teach.beamforming.fast", "aisac_teach.metrics"):
        monkeypatch.setattr(cachekey, "module_source", edited(name, "\nEXTRA_CONSTANT = 1\n"))
        assert rm.rate_map_key(sc, 0, "fast") != key, name
    # ... a comment or a docstring does not
    monkeypatch.setattr(cachekey, "module_source", edited("aisac_teach.beamforming.fast", "\n# a new comment\n"))
    assert rm.rate_map_key(sc, 0, "fast") == key
    monkeypatch.setattr(cachekey, "module_source", real)
    assert rm.rate_map_key(sc, 0, "fast") == key


def test_each_source_text_is_parsed_once_however_many_keys_a_run_computes(monkeypatch):
    # reproduce computes dozens of keys over the same modules: the digest is memoised by the text
    cachekey.source_digest.cache_clear()
    parsed = []
    real_parse = ast.parse
    monkeypatch.setattr(cachekey.ast, "parse", lambda src, *a, **k: parsed.append(src) or real_parse(src, *a, **k))
    first = cachekey.code_key()
    n_first = len(parsed)
    assert n_first >= len(cachekey.code_modules())  # every module read once
    assert cachekey.code_key() == first and len(parsed) == n_first  # the second key parses nothing
    real = cachekey.module_source
    monkeypatch.setattr(cachekey, "module_source",
                        lambda mod: real(mod) + ("\nEXTRA_CONSTANT = 1\n" if mod == "aisac_teach.params" else ""))
    assert cachekey.code_key() != first and len(parsed) == n_first + 1  # only the edited text is new


def test_a_registered_method_keys_on_its_own_module_source(monkeypatch, tmp_path):
    mod_path = tmp_path / "toy_bf_method.py"
    code = textwrap.dedent('''
        """A method in a module of its own."""
        from aisac_teach import beamforming as bf


        def toy(prob, *, rng, **options):
            x = bf.update_receivers(prob, bf.initial_beams(prob, "{kind}"))
            return bf.MethodOutput(x=x)
    ''')
    mod_path.write_text(code.format(kind="mrt"))
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("toy_bf_method")
    try:
        monkeypatch.setitem(bf.METHODS, "toy", mod.toy)
        sc = small_scenario()
        k1 = rm.rate_map_key(sc, 1, "toy")
        mod_path.write_text(code.format(kind="rzf"))
        importlib.reload(mod)
        monkeypatch.setitem(bf.METHODS, "toy", mod.toy)
        k2 = rm.rate_map_key(sc, 1, "toy")
        assert k1 != k2
        assert rm.rate_map_key(sc, 1, "fast") == rm.rate_map_key(sc, 1, "fast")  # others unaffected
    finally:
        sys.modules.pop("toy_bf_method", None)


def test_a_method_without_readable_source_cannot_be_cached_silently(monkeypatch):
    ns = {}
    exec("def nosource(prob, *, rng, **o):\n    return None\n", ns)  # no file behind it
    ns["nosource"].__module__ = "not_a_module_anywhere"
    monkeypatch.setitem(bf.METHODS, "nosource", ns["nosource"])
    with pytest.raises(ValueError, match="cannot read the source"):
        rm.rate_map_key(small_scenario(), 0, "nosource")


# ----------------------------------------------------------------------------
# the layers of the tree
# ----------------------------------------------------------------------------
MODEL = {"errors", "params", "geometry", "channels", "metrics", "schedules"}
LAYER = {**{m: 0 for m in MODEL}, "drawing": 0, "beamforming": 1, "trajectory": 1, "reproduce": 2,
         "plotting": 3, "examples": 3}


def _top(path: pathlib.Path) -> str:
    rel = path.relative_to(PKG).with_suffix("").parts
    return rel[0]


def _imports(path: pathlib.Path):
    """Top-level aisac_teach modules a file imports (relative or absolute), wherever the import statement is."""
    tree = ast.parse(path.read_text())
    depth = len(path.relative_to(PKG).parts) - 1  # 0: aisac_teach/x.py, 1: aisac_teach/pkg/x.py
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                up = node.level - 1
                if up > depth:
                    continue
                base = list(path.relative_to(PKG).parts[:depth - up]) + (node.module.split(".") if node.module else [])
                if base:
                    yield base[0]
                else:  # from . import x (in the package root)
                    yield from (a.name for a in node.names)
            elif node.module and node.module.startswith("aisac_teach."):
                yield node.module.split(".")[1]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("aisac_teach."):
                    yield a.name.split(".")[1]


def test_no_import_runs_upward():
    bad = []
    for path in PKG.rglob("*.py"):
        if path.parent == PKG and path.name in ("__init__.py", "__main__.py"):
            continue  # the package root re-exports every layer; the shim runs the CLI
        top = _top(path)
        for target in set(_imports(path)):
            if target in LAYER and top in LAYER and LAYER[target] > LAYER[top]:
                bad.append(f"{path.relative_to(PKG)} imports {target}")
    assert not bad, bad


def test_no_module_over_450_lines():
    long = {str(p.relative_to(PKG)): n for p in PKG.rglob("*.py") if (n := len(p.read_text().splitlines())) > 450}
    assert not long, long


def test_each_subpackage_lists_its_public_names():
    for name in ("beamforming", "trajectory", "reproduce"):
        mod = importlib.import_module(f"aisac_teach.{name}")
        assert mod.__all__ and all(hasattr(mod, n) or importlib.util.find_spec(f"aisac_teach.{name}.{n}")
                                   for n in mod.__all__), name
    for n in at.__all__:
        assert hasattr(at, n), n


# ----------------------------------------------------------------------------
# one figure with a toy scheme and a toy method; a toy baseline
# ----------------------------------------------------------------------------
def fast_light(prob, *, rng, **options):
    """Toy method: the fast method with a short exploration (a contributor's cheaper variant)."""
    from aisac_teach.beamforming.fast import solve_fast

    return solve_fast(prob, rng=rng, n_explore=64, n_local=4)


def test_a_registered_scheme_and_method_run_through_a_figure(monkeypatch, tmp_path):
    from aisac_teach.reproduce import experiments as E
    from aisac_teach.reproduce import figures as F

    monkeypatch.setitem(bf.METHODS, "light", fast_light)
    monkeypatch.setitem(trj.SCHEMES, "lowest", lowest_row_first)
    s = E.Settings.tiny(method="light", schemes=("lowest", "dp"), periods=(5,))
    with E.Executor(jobs=1, cache_dir=tmp_path, progress=False) as ex:
        d5 = E.run_figure("fig5", s, ex)
        d6 = E.run_figure("fig6a", s, ex)
    # the figure's maps are the registered method's rate maps, in the files rate_map reads
    sc = E.scenario_for(s, s.ue_seed, T=1)
    for psi in (0, 1):
        m = at.rate_map(sc, psi, "light", cache_dir=tmp_path, jobs=1, progress=False)
        np.testing.assert_array_equal(np.array(d5["maps"][str(psi)], float), np.where(np.isfinite(m), m, np.nan))
    assert np.isfinite(np.array(d5["maps"]["0"], float)).any()
    # the toy scheme is planned, checked and scored like the built-ins, and never beats the optimum
    got = {(t["psi"], t["scheme"]): t for t in d5["trajectories"]}
    assert set(got) == {(psi, sch) for psi in (0, 1) for sch in ("lowest", "dp")}
    for psi in (0, 1):
        if got[(psi, "lowest")]["cells"] is not None:
            assert at.is_valid_path(E.scenario_for(s, s.ue_seed, T=s.fig5_T), got[(psi, "lowest")]["cells"])
            assert got[(psi, "lowest")]["average"] <= got[(psi, "dp")]["average"] + 1e-9
    assert {r["scheme"] for r in d6["rows"]} == {"lowest", "dp"}
    # and drawn: the toy scheme gets a plain style with its own name in the legend
    import matplotlib

    matplotlib.use("Agg")
    fig = F.draw("fig6a", d6)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert any(lab.startswith("lowest") for lab in labels) and any(lab.startswith("DP optimum") for lab in labels)
    matplotlib.pyplot.close(fig)


def test_a_registered_baseline_runs_through_baseline_beamforming(monkeypatch):
    def half_power(scenario, q, psi, *, reference=None, seed=0):
        """Toy baseline: the equal-power beams at half the power."""
        b = bf.BASELINES["equal_power"](scenario, q, psi, reference=reference, seed=seed)
        return at.Beams(W=0.5 * b.W, V=b.V, R=b.R, U=b.U)

    monkeypatch.setitem(bf.BASELINES, "half_power", half_power)
    sc = small_scenario(grid_n=3, N=3)
    q = sc.position_of(1, 1)
    ref = at.optimize_beamforming(sc, q, 0, "fast", allow_infeasible=True).beams
    half = at.baseline_beamforming(sc, q, 0, "half_power", reference=ref)
    full = at.baseline_beamforming(sc, q, 0, "equal_power", reference=ref)
    assert half.method == "half_power"
    # re-evaluated by the model: half the transmit power of the equal-power beams
    assert np.trace(half.beams.W.sum(axis=0)).real == pytest.approx(0.5 * np.trace(full.beams.W.sum(axis=0)).real)
    assert half.throughput == pytest.approx(at.evaluate(sc, q, half.beams, 0).throughput, rel=1e-12)
    with pytest.raises(ValueError, match=r"kind must be one of \('equal_power', 'random', 'equal_split', 'half_power'\)"):
        at.baseline_beamforming(sc, q, 0, "zf")
