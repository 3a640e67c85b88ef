"""Every refusal of a misspelt name on the Python side ends with the closest names allowed
(issue #23, "did you mean"): plant parameters, controller parameters, sweep grid keys,
tune space keys and objectives, metrics, the TOML files' keys, sections and kinds, and the
command line's commands, a misspelt keyword of the controllers, plants, estimator and entry
points, and the core's refusals (uncertainty keys, plant kinds, parameter names). One rule,
the core's (``src/suggest.rs``: difflib's close matches, case ignored), picks the names; one
helper (``_args.did_you_mean``) makes the Python layer's suffix."""

import difflib
import inspect
import random
import subprocess
import sys

import pytest
from hostile import examples
from hypothesis import given, settings
from hypothesis import strategies as st

import smpc_rs as sr
from smpc_rs._args import did_you_mean
from smpc_rs.apps.cli import build_parser
from smpc_rs.apps.config import ConfigError, load_sweep, load_tune

SHIP = sr.models.ShipCourse()
CTRL = sr.SMPC(lam=[-0.5], gamma=0.2, sigma=0.5)


def difflib_rule(given, names):
    """The rule written the obvious way: ``difflib.get_close_matches`` over the case-folded
    names (the first three of those that fold alike to a close one)."""
    by_folded = {}
    for name in names:
        by_folded.setdefault(name.lower(), []).append(name)
    close = difflib.get_close_matches(given.lower(), list(by_folded), n=3)
    return [name for folded in close for name in by_folded[folded]][:3]


def long_name(length_and_seed):
    length, seed = length_and_seed
    return "".join(random.Random(seed).choices("ab", k=length))


#: Short names over a few letters, so that close names are common, and long ones (where
#: difflib's rule drops the characters of a misspelt name of 200 or more that are
#: "popular").
SHORT = st.text(alphabet="abcABC_1.", max_size=8)
LONG = st.tuples(st.integers(150, 260), st.integers(0, 99)).map(long_name)
NAMES = st.tuples(st.lists(SHORT, max_size=6), st.lists(LONG, max_size=1)).map(lambda parts: parts[0] + parts[1])


@settings(max_examples=examples(2000), deadline=None)
@given(SHORT | LONG, NAMES)
def test_the_cores_rule_is_difflibs(word, names):
    assert sr._core.closest_names(word, names) == difflib_rule(word, names)


def test_the_cores_rule_on_chosen_cases():
    cases = [
        ("gama", ["lam", "gamma", "sigma", "weight"]),
        ("K", ["ts", "T", "k", "alpha"]),
        ("alfa", ["ts", "T", "K", "alpha"]),
        ("x", ["X", "x", "xx"]),
        ("", ["", "a"]),
        ("a" * 210, ["a" * 200, "b" * 200, "a" * 100 + "b"]),
    ]
    for word, names in cases:
        assert sr._core.closest_names(word, names) == difflib_rule(word, names), (word, names)
    assert sr._core.closest_names("gama", ["lam", "gamma", "sigma"]) == ["gamma", "sigma"]
    # A misspelt name of 200 or more: its "popular" characters start no match (difflib's
    # autojunk), so a name one character off at the start matches nothing.
    assert sr._core.closest_names("ab" * 105, ["b" + "ab" * 100, "ab" * 100]) == ["ab" * 100]


def test_the_suffix_names_the_closest_names():
    assert did_you_mean("gama", ["lam", "gamma", "weight"]) == "; did you mean 'gamma'?"
    assert did_you_mean("k", ["ts", "T", "K", "alpha"]) == "; did you mean 'K'?", "case ignored"
    assert did_you_mean("rms_eror", ["rms_error", "max_abs_error", "effort"]) == (
        "; did you mean 'rms_error' or 'max_abs_error'?"
    ), "the closest first"
    assert did_you_mean("zzz", ["rms_error", "effort"]) == "", "nothing close: nothing said"
    assert did_you_mean(3, ["a"]) == "" and did_you_mean(None, ["None"]) == "", "only a name is a misspelt name"
    assert did_you_mean("a", [f"a{i}" for i in range(9)]).count("'") == 6, "at most three"


def test_a_plant_parameter():
    with pytest.raises(sr.ArgumentTypeError, match=r"has no parameter 'k'; .*; did you mean 'K'\?$"):
        SHIP.with_params(k=0.07)


def test_a_controller_parameter():
    with pytest.raises(
        sr.ArgumentTypeError, match=r"SMPC has no parameter 'gama'; its parameters are lam, gamma,"
    ) as e:
        sr.SMPC(lam=[-0.5], gama=0.2)
    assert str(e.value).endswith("; did you mean 'gamma' or 'sigma'?")
    assert (e.value.name, e.value.value) == ("gama", 0.2) and isinstance(e.value, TypeError)
    assert sr.SMPC(lam=[-0.5], gamma=0.2).gamma == 0.2, "the names it has still pass"


@pytest.mark.parametrize(
    ("key", "meant"),
    [("gama", "'gamma' or 'sigma'"), ("plant.k", "'plant.K'"), ("uncertainty.alfa", "'uncertainty.alpha'")],
)
def test_a_sweep_grid_key(key, meant):
    with pytest.raises(sr.ParameterError, match=rf"grid key '{key}' is not .*; did you mean {meant}") as e:
        sr.sweep(SHIP, CTRL, {key: [0.1]}, 2, 10)
    assert e.value.value == key


def test_a_tune_space_key_and_objective():
    with pytest.raises(sr.ParameterError, match=r"space key 'sigam' is not .*; did you mean 'sigma' or 'gamma'\?$"):
        sr.tune(SHIP, CTRL, {"sigam": (0.1, 0.5)}, "mean:rms_error", 2, 10, trials=1)
    with pytest.raises(sr.ParameterError, match=r"got 'p95:setling_time'; did you mean 'p95:settling_time'"):
        sr.tune(SHIP, CTRL, {"sigma": (0.1, 0.5)}, "p95:setling_time", 2, 10, trials=1)
    with pytest.raises(sr.ParameterError, match=r"got 'maen:iae'; did you mean 'mean:iae'"):
        sr.tune(SHIP, CTRL, {"sigma": (0.1, 0.5)}, "maen:iae", 2, 10, trials=1)


def test_a_metric():
    mc = sr.monte_carlo(SHIP, CTRL, 10, runs=2)
    with pytest.raises(sr.UnknownKeyError, match=r"no metric 'rms_eror'; .*; did you mean 'rms_error'"):
        mc.metrics["rms_eror"]
    with pytest.raises(sr.UnknownKeyError, match=r"no summary entry 'mean_iea'; .*; did you mean 'mean_iae'"):
        mc.summary()["mean_iea"]
    with pytest.raises(sr.UnknownKeyError, match=r"no metric 'overshot'; .*; did you mean 'overshoot'\?$"):
        sr.simulate(SHIP, CTRL, 10).metrics()["overshot"]
    with pytest.raises(sr.ParameterError, match=r"got 'efort'; did you mean 'effort'\?$"):
        sr.sweep(SHIP, CTRL, {"gamma": [0.1, 0.2]}, 2, 10).lowest("efort")
    with pytest.raises(sr.ParameterError, match=r"metrics must be one of .*, got 'tv'; did you mean 'tv_u'\?$"):
        mc.plot(metrics=["tv"])


def write(tmp_path, text):
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


GOOD = """plant = "ShipCourse"
[controller]
lam = [-0.5]
[study]
steps = 20
runs = 2
[grid]
gamma = [0.1, 0.2]
"""


@pytest.mark.parametrize(
    ("old", "new", "meant"),
    [
        ("[study]\n", "[studdy]\n", "'study'"),  # a section
        ("runs = 2", "run = 2", "'runs'"),  # a key of a section
        ('plant = "ShipCourse"', 'plant = "ShipCoarse"', "'ShipCourse'"),  # the plant's class
        ("gamma = [0.1, 0.2]", "gamma = [0.1, 0.2]\n[[disturbance]]\nkind = 'Gausian'\nstd = 0.1", "'Gaussian'"),
        ("gamma = [0.1, 0.2]", "gamma = [0.1, 0.2]\n[uncertainty]\nK = { unifrom = 0.1 }", "'uniform'"),
    ],
)
def test_a_toml_name(tmp_path, old, new, meant):
    assert GOOD.count(old) == 1
    path = write(tmp_path, GOOD.replace(old, new))
    with pytest.raises((ConfigError, sr.SmpcError), match=rf"did you mean {meant}"):
        load_sweep(path)
    load_sweep(write(tmp_path, GOOD))  # the file as it should be is fine


def test_a_toml_grid_key_and_sampler(tmp_path):
    with pytest.raises(sr.SmpcError, match=r"did you mean 'gamma'"):
        load_sweep(write(tmp_path, GOOD.replace("gamma = [0.1, 0.2]", "gamm = [0.1, 0.2]")))
    tune = GOOD.replace("[grid]\ngamma = [0.1, 0.2]\n", "[tune]\nobjective = 'mean:rms_error'\nsampler = 'tpf'\n")
    with pytest.raises(ConfigError, match=r"sampler must be one of tpe, .*, got 'tpf'; did you mean 'tpe'\?$"):
        load_tune(write(tmp_path, tune + "[tune.space]\nsigma = { uniform = [0.0, 0.5] }\n"))


def test_a_command_and_a_choice(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["stability-mapp", "--out", "x.png"])
    assert e.value.code == 2
    assert capsys.readouterr().err.rstrip().endswith("did you mean 'stability-map'?")
    proc = subprocess.run(
        [sys.executable, "-m", "smpc_rs.apps.cli", "reproduc", "--out", "x"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "invalid choice: 'reproduc'" in proc.stderr
    assert proc.stderr.rstrip().endswith("; did you mean 'reproduce'?")


def test_a_misspelt_uncertainty_key_is_refused_by_the_core_with_the_closest_name():
    with pytest.raises(sr.ParameterError) as e:
        sr.monte_carlo(SHIP, CTRL, 10, 2, uncertainty={"alfa": 0.1})
    assert str(e.value) == (
        "uncertainty must be keyed by parameters of ShipCourse (ts, T, K, alpha), got \"alfa\"; did you mean 'alpha'?"
    )
    assert (e.value.name, e.value.allowed, e.value.value) == (
        "uncertainty",
        "keyed by parameters of ShipCourse (ts, T, K, alpha)",
        "alfa",
    )
    with pytest.raises(sr.ParameterError, match=r"got \"k\"; did you mean 'K'\?$"):
        sr.sweep(SHIP, CTRL, {"gamma": [0.1]}, 2, 10, uncertainty={"k": 0.1})
    with pytest.raises(sr.ParameterError, match=r'got "zzz"$'):
        sr.monte_carlo(SHIP, CTRL, 10, 2, uncertainty={"zzz": 0.1})
    with pytest.raises(sr.ParameterError) as e:  # a long key is cut in the message, kept whole in .value
        sr.monte_carlo(SHIP, CTRL, 10, 2, uncertainty={"K" * 100: 0.1})
    assert str(e.value).endswith(f'got "{"K" * 24}"... (100 characters)') and e.value.value == "K" * 100


def test_the_cores_plant_kind_and_parameter_refusals_say_the_closest_name():
    with pytest.raises(sr.ParameterError) as e:
        sr._core.Plant("ShipCorse")
    assert str(e.value) == (
        'unknown plant kind "ShipCorse"; the built-in plants are ShipCourse, Manipulator, '
        "InternalBenchmark, NonMinimumPhase; did you mean 'ShipCourse'?"
    )
    with pytest.raises(sr.ParameterError) as e:
        sr._core.Plant("Manipulator", {"grv": 9.0})
    assert str(e.value) == (
        "Manipulator has no parameter \"grv\"; its parameters are ts, m, l, b, grav; did you mean 'grav'?"
    )
    assert e.value.name == "grv"


RUN = sr.simulate(SHIP, CTRL, 20)
STUDY = sr.monte_carlo(SHIP, CTRL, 20, 2, uncertainty={"K": 0.1})
SWEPT = sr.sweep(SHIP, CTRL, {"gamma": [0.1, 0.2]}, 2, 20)


def python_plant(**kw):
    return sr.models.PythonPlant(1, 0, f=lambda xi, eta, p: 0.5 * xi[0], g=lambda xi, eta, p: 1.0, **kw)


def state_space(**kw):
    return sr.models.StateSpace(states=["x"], output="x", rhs=["-x + u"], ts=0.1, **kw)


#: ``(owner, call with the keyword, the keyword, the parameters there are, the names meant)``.
KEYWORDS = [
    ("SMPC", lambda **kw: sr.SMPC(lam=[-0.5], **kw), "sigam", sr.SMPC, "'sigma' or 'gamma'"),
    ("ReachingLawSMC", lambda **kw: sr.ReachingLawSMC([-0.5], 1.0, 0.1, 0.1, **kw), "ep", sr.ReachingLawSMC, "'eps'"),
    (
        "BoundaryLayerSMC",
        lambda **kw: sr.BoundaryLayerSMC([-0.5], 1.0, 0.1, 0.1, 0.1, **kw),
        "U_max",
        sr.BoundaryLayerSMC,
        "'u_max' or 'du_max' or 'u_min'",
    ),
    ("ShipCourse", lambda **kw: sr.models.ShipCourse(**kw), "KK", sr.models.ShipCourse, "'K'"),
    ("Manipulator", lambda **kw: sr.models.Manipulator(**kw), "gravity", sr.models.Manipulator, "'grav'"),
    ("InternalBenchmark", lambda **kw: sr.models.InternalBenchmark(**kw), "b_0", sr.models.InternalBenchmark, "'b0'"),
    ("NonMinimumPhase", lambda **kw: sr.models.NonMinimumPhase(**kw), "cc", sr.models.NonMinimumPhase, "'c'"),
    ("PythonPlant", python_plant, "param", sr.models.PythonPlant, "'params'"),
    (
        "Expression",
        lambda **kw: sr.models.Expression(1, 0, "0.5*x1", "1", **kw),
        "dgian",
        sr.models.Expression,
        "'dgain'",
    ),
    ("StateSpace", state_space, "substep", sr.models.StateSpace, "'substeps'"),
    ("EKF", lambda **kw: sr.estimation.EKF(SHIP, 1e-4, 1e-3, **kw), "xx0", sr.estimation.EKF, "'x0'"),
    ("simulate", lambda **kw: sr.simulate(SHIP, CTRL, 10, **kw), "referenc", sr.simulate, "'reference'"),
    ("monte_carlo", lambda **kw: sr.monte_carlo(SHIP, CTRL, 10, 2, **kw), "sed", sr.monte_carlo, "'seed'"),
    # sweep and tune pass their other keywords on to monte_carlo, which refuses them
    ("monte_carlo", lambda **kw: sr.sweep(SHIP, CTRL, {"gamma": [0.1]}, 2, 10, **kw), "x_0", sr.monte_carlo, "'x0'"),
    (
        "monte_carlo",
        lambda **kw: sr.tune(SHIP, CTRL, {"gamma": (0.1, 0.3)}, "mean:rms_error", 2, 10, trials=1, **kw),
        "transiant",
        sr.monte_carlo,
        "'transient'",
    ),
    ("surface_from_poles", lambda **kw: sr.surface_from_poles([0.5], **kw), "pole", sr.surface_from_poles, "'poles'"),
    # the results' methods
    ("SimulationResult.metrics", lambda **kw: RUN.metrics(**kw), "hf_cutof", RUN.metrics, "'hf_cutoff'"),
    ("SimulationResult.plot", lambda **kw: RUN.plot(**kw), "unit", RUN.plot, "'units'"),
    ("MonteCarloResult.plot", lambda **kw: STUDY.plot(**kw), "agains", STUDY.plot, "'against' or 'bins'"),
    ("SweepResult.lowest", lambda **kw: SWEPT.lowest(**kw), "metrc", SWEPT.lowest, "'metric'"),
    ("SweepResult.plot", lambda **kw: SWEPT.plot(**kw), "annotated", SWEPT.plot, "'annotate'"),
]


@pytest.mark.parametrize(("owner", "call", "keyword", "target", "meant"), KEYWORDS, ids=[k[2] for k in KEYWORDS])
def test_a_misspelt_keyword(owner, call, keyword, target, meant):
    names = [n for n in inspect.signature(target).parameters]
    with pytest.raises(sr.ArgumentTypeError) as e:
        call(**{keyword: 0.25})
    assert str(e.value) == (
        f"{owner} has no parameter {keyword!r}; its parameters are {', '.join(names)}; did you mean {meant}?"
    )
    assert (e.value.name, e.value.allowed, e.value.value) == (
        keyword,
        f"a parameter of {owner} ({', '.join(names)})",
        0.25,
    )
    assert isinstance(e.value, TypeError) and not isinstance(e.value, sr.SmpcError)


def test_the_keywords_there_are_still_pass_and_signatures_are_kept():
    assert sr.models.ShipCourse(K=0.07).params["K"] == 0.07
    assert sr.ReachingLawSMC([-0.5], q=1.0, eps=0.1, ts=0.1, phi=0.2).phi == 0.2
    assert sr.BoundaryLayerSMC([-0.5], 1.0, 0.1, 0.1, phi=0.3, u_max=1.0).u_max == 1.0
    assert sr.estimation.EKF(SHIP, 1e-4, 1e-3, x0=[0.1, 0.0]).state[0] == 0.1
    assert list(inspect.signature(sr.models.ShipCourse).parameters) == ["ts", "T", "K", "alpha"]
    assert list(inspect.signature(sr.BoundaryLayerSMC).parameters)[:5] == ["lam", "q", "eps", "ts", "phi"]
    assert list(inspect.signature(sr.simulate).parameters)[:3] == ["plant", "controller", "steps"]
    with pytest.raises(TypeError, match="multiple values for argument 'ts'"):
        sr.models.ShipCourse(0.1, ts=0.2)  # a name given twice is Python's own refusal


#: Public callables not called with a stray keyword, and why: results and records the
#: package builds (never the user), classes that cannot be built or are abstract, and the
#: helpers whose warnings count frames (``stacklevel``) or that take no arguments.
NOT_CALLED = {
    "SimulationResult", "MonteCarloResult", "SweepResult", "TuneResult", "InternalDynamicsResult",
    "ZeroDynamics", "Objective", "Validation", "Trials",
    "BoundLaw", "BatchLaw", "Plant", "Disturbance", "Uncertainty",
    "warn_if_unstable_design", "quiet_design_warnings",
}  # fmt: skip


def public_callables():
    import smpc_rs.distributed
    import smpc_rs.interop.control
    import smpc_rs.tuning

    modules = [sr, sr.models, sr.estimation, sr.disturbance, sr.uncertainty, sr.analysis]
    modules += [smpc_rs.distributed, smpc_rs.tuning, smpc_rs.interop.control]
    seen = {}
    for module in modules:
        for name in module.__all__:
            obj = getattr(module, name)
            if callable(obj) and not (isinstance(obj, type) and issubclass(obj, (BaseException, Warning))):
                seen.setdefault(id(obj), (f"{module.__name__}.{name}", obj))
    return sorted(seen.values(), key=lambda entry: entry[0])


def takes_any_keyword(obj):
    """sweep, tune and the distributed helpers pass their other keywords on to monte_carlo,
    which refuses a stray one (test_a_misspelt_keyword)."""
    return any(p.kind is p.VAR_KEYWORD for p in inspect.signature(obj).parameters.values())


CALLED = [
    (name, obj)
    for name, obj in public_callables()
    if name.rpartition(".")[2] not in NOT_CALLED and not takes_any_keyword(obj)
]


@pytest.mark.parametrize(("name", "obj"), CALLED, ids=[name for name, _ in CALLED])
def test_every_public_callable_refuses_a_stray_keyword_with_the_names_it_takes(name, obj):
    signature = inspect.signature(obj)
    with pytest.raises(sr.ArgumentTypeError) as e:
        obj(zzz_stray=1)
    known = [n for n, p in signature.parameters.items() if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    owner = name.rpartition(".")[2]
    assert str(e.value) == f"{owner} has no parameter 'zzz_stray'; its parameters are {', '.join(known)}"
    assert (e.value.name, e.value.value) == ("zzz_stray", 1)


def test_the_walk_covers_the_entry_points():
    names = {name for name, _ in CALLED}
    assert {"smpc_rs.simulate", "smpc_rs.SMPC", "smpc_rs.models.ShipCourse", "smpc_rs.estimation.EKF"} <= names
    assert {"smpc_rs.analysis.spectral_radius", "smpc_rs.disturbance.Gaussian", "smpc_rs.uncertainty.Normal"} <= names
    calls = [(name, obj) for name, obj in public_callables() if name.rpartition(".")[2] not in NOT_CALLED]
    assert {"smpc_rs.sweep", "smpc_rs.tune"} <= {name for name, obj in calls if takes_any_keyword(obj)}
    assert NOT_CALLED <= {name.rpartition(".")[2] for name, _ in public_callables()}, "no stale exclusion"
    assert len(names) > 40
