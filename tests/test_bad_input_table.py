"""One table of bad inputs to every public function and constructor.

Each row: what is called, which parameter is bad, and a token of the allowed
range that the message must contain.  Expected: a ``ValueError`` or
``TypeError`` whose message names the parameter (as a word) and states its
allowed range or type -- never a traceback from inside numpy, scipy or
python-control, and never a silently accepted value.
"""

import html
import re

import numpy as np
import pytest

import uuvlib as uv

NOM = uv.VehicleParams()
NAN, INF = float("nan"), float("inf")


def vp(**kw):
    return lambda: uv.VehicleParams(**kw)


def ctor(C, **kw):
    return lambda: C(NOM, **kw)


def sim(**kw):
    kw.setdefault("t_final", 0.5)
    return lambda: uv.simulate(uv.PID(NOM), NOM, **kw)


def _res():
    return uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0)


def metrics(threshold):
    return lambda: _res().metrics(threshold)


def proj(**kw):
    args = dict(theta=np.zeros(3), y=np.ones(3), theta_max=np.array([2.0, 60.0, 40.0]))
    args.update(kw)
    return lambda: uv.proj(**args)


def rows():
    R = []

    def add(ident, call, name, token):
        R.append(pytest.param(call, name, token, id=ident))

    # ---- VehicleParams fields: m, mu1, mu2, alpha, T_max > 0; v_c finite; batches 1-D, same length
    for f in ("m", "mu1", "mu2", "alpha", "T_max"):
        for bad, tag in ((-1.0, "neg"), (0.0, "zero"), (NAN, "nan"), (INF, "inf")):
            add(f"VehicleParams-{f}-{tag}", vp(**{f: bad}), f, ">")
        add(f"VehicleParams-{f}-str", vp(**{f: "10"}), f, "real number")
        add(f"VehicleParams-{f}-None", vp(**{f: None}), f, "real number")
        add(f"VehicleParams-{f}-2d", vp(**{f: [[1.0, 2.0]]}), f, "dimension")
        add(f"VehicleParams-{f}-neg-in-batch", vp(**{f: [1.0, -1.0]}), f, ">")
        add(f"VehicleParams-{f}-empty-batch", vp(**{f: []}), f, "shape")
    for bad, tag in ((NAN, "nan"), (INF, "inf"), ("0.5", "str")):
        add(f"VehicleParams-v_c-{tag}", vp(v_c=bad), "v_c", "finite" if tag != "str" else "real number")
    add("VehicleParams-batch-lengths", vp(m=[1.0, 2.0], mu1=[1.0, 2.0, 3.0]), "m", "shape")
    add("VehicleParams-replace-bad", lambda: NOM.replace(alpha=-0.8), "alpha", ">")

    # ---- perturbed / sample / corners / bounds: spread in [0, 1), n integer >= 1
    for bad, tag in ((-0.1, "neg"), (1.0, "one"), (NAN, "nan"), (INF, "inf"), ("0.2", "str"), ([0.2], "list")):
        add(f"perturbed-spread-{tag}", (lambda b: lambda: NOM.perturbed(b, seed=1))(bad), "spread", "in [")
        add(f"sample-spread-{tag}", (lambda b: lambda: uv.VehicleParams.sample(3, b, seed=1))(bad), "spread", "in [")
        add(f"corners-spread-{tag}", (lambda b: lambda: NOM.corners(b))(bad), "spread", "in [")
        add(f"bounds-spread-{tag}", (lambda b: lambda: NOM.bounds(b))(bad), "spread", "in [")
    for bad, tag in ((0, "zero"), (-3, "neg"), (2.5, "float"), ("3", "str"), (True, "bool"), (None, "None"),
                     (NAN, "nan"), ([3], "list")):
        add(f"sample-n-{tag}", (lambda b: lambda: uv.VehicleParams.sample(b, 0.2, seed=1))(bad), "n", ">=")
    add("sample-base-bad", lambda: uv.VehicleParams.sample(3, 0.2, seed=1, mu2=-15.0), "mu2", ">")

    # ---- every controller: model and Ts
    for C in uv.CONTROLLERS:
        c = C.__name__
        for bad, tag in ((0.0, "zero"), (-0.01, "neg"), (NAN, "nan"), (INF, "inf")):
            add(f"{c}-Ts-{tag}", (lambda C, b: lambda: C(NOM, Ts=b))(C, bad), "Ts", ">")
        add(f"{c}-Ts-str", (lambda C: lambda: C(NOM, Ts="0.01"))(C), "Ts", "real number")
        add(f"{c}-Ts-list", (lambda C: lambda: C(NOM, Ts=[0.01]))(C), "Ts", "real number")
        add(f"{c}-model-dict", (lambda C: lambda: C({"m": 10.0}))(C), "model", "VehicleParams")
        add(f"{c}-model-batch", (lambda C: lambda: C(NOM.corners(0.2)))(C), "model", "single vehicle")

    # ---- PID: kp, ki, kd >= 0; sigma > 0 or None; antiwindup one of three
    for g in ("kp", "ki", "kd"):
        for bad, tag in ((-1.0, "neg"), (NAN, "nan"), (INF, "inf")):
            add(f"PID-{g}-{tag}", ctor(uv.PID, **{g: bad}), g, ">=")
        add(f"PID-{g}-str", ctor(uv.PID, **{g: "40"}), g, "real number")
        add(f"PID-{g}-list", ctor(uv.PID, **{g: [40.0]}), g, "real number")
        add(f"PID-{g}-array", ctor(uv.PID, **{g: np.array([40.0, 1.0])}), g, "real number")
    for bad, tag in ((0.0, "zero"), (-0.05, "neg"), (NAN, "nan"), ("0.05", "str")):
        add(f"PID-sigma-{tag}", ctor(uv.PID, sigma=bad), "sigma", ">" if tag != "str" else "real number")
    for bad, tag in (("Back-Calculation", "case"), ("", "empty"), (None, "None"), (1, "int"), (["notes"], "list")):
        add(f"PID-antiwindup-{tag}", ctor(uv.PID, antiwindup=bad), "antiwindup", "one of")

    # ---- Backstepping, FeedbackLinearization: k1, k2 > 0; from_natural_frequency omega_n, damping > 0
    for C in (uv.Backstepping, uv.FeedbackLinearization):
        for g in ("k1", "k2"):
            for bad, tag in ((0.0, "zero"), (-1.0, "neg"), (NAN, "nan"), (INF, "inf")):
                add(f"{C.__name__}-{g}-{tag}", ctor(C, **{g: bad}), g, ">")
            add(f"{C.__name__}-{g}-str", ctor(C, **{g: "1"}), g, "real number")
    for g in ("omega_n", "damping"):
        for bad, tag in ((0.0, "zero"), (-1.0, "neg"), (NAN, "nan"), ("1", "str")):
            add(f"FL.from_natural_frequency-{g}-{tag}",
                (lambda g, b: lambda: uv.FeedbackLinearization.from_natural_frequency(NOM, **{g: b}))(g, bad),
                g, ">" if tag != "str" else "real number")

    # ---- SlidingMode: k_s, beta0, eps > 0; spread in [0, 1); v_c_max >= 0; rho one of two
    for g in ("k_s", "beta0", "eps"):
        for bad, tag in ((0.0, "zero"), (-1.0, "neg"), (NAN, "nan"), (INF, "inf")):
            add(f"SlidingMode-{g}-{tag}", ctor(uv.SlidingMode, **{g: bad}), g, ">")
        add(f"SlidingMode-{g}-str", ctor(uv.SlidingMode, **{g: "1"}), g, "real number")
    for bad, tag in ((-0.1, "neg"), (1.0, "one"), (NAN, "nan")):
        add(f"SlidingMode-spread-{tag}", ctor(uv.SlidingMode, spread=bad), "spread", "in [")
    for bad, tag in ((-0.5, "neg"), (NAN, "nan"), (INF, "inf")):
        add(f"SlidingMode-v_c_max-{tag}", ctor(uv.SlidingMode, v_c_max=bad), "v_c_max", ">=")
    add("SlidingMode-rho-bad", ctor(uv.SlidingMode, rho="nominal"), "rho", "one of")

    # ---- LQR and MRAC: Q (3,3) symmetric PSD or (3,) >= 0 with Q[0,0] > 0; R > 0; antiwindup
    for C in (uv.LQR, uv.MRAC):
        c = C.__name__
        add(f"{c}-Q-shape22", ctor(C, Q=np.eye(2)), "Q", "shape")
        add(f"{c}-Q-shape4", ctor(C, Q=[1.0, 0.0, 1.0, 1.0]), "Q", "shape")
        add(f"{c}-Q-scalar", ctor(C, Q=2.0), "Q", "shape")
        add(f"{c}-Q-negdiag", ctor(C, Q=[2.0, 0.0, -200.0]), "Q", ">=")
        add(f"{c}-Q-nonsym", ctor(C, Q=[[2, 1, 0], [0, 0, 0], [0, 0, 200]]), "Q", "symmetric")
        add(f"{c}-Q-indefinite", ctor(C, Q=[[2, 0, 0], [0, -1, 0], [0, 0, 200]]), "Q", "semidefinite")
        add(f"{c}-Q-nan", ctor(C, Q=np.diag([2.0, NAN, 200.0])), "Q", "finite")
        add(f"{c}-Q-str", ctor(C, Q="diag(2, 0, 200)"), "Q", "array")
        add(f"{c}-Q-str-element", ctor(C, Q=[2.0, "zero", 200.0]), "Q", "array")
        add(f"{c}-Q-None", ctor(C, Q=None), "Q", "shape")
        add(f"{c}-Q-no-integral-weight", ctor(C, Q=[0.0, 0.0, 200.0]), "Q", "> 0")
        for bad, tag in ((0.0, "zero"), (-0.02, "neg"), (NAN, "nan"), (INF, "inf")):
            add(f"{c}-R-{tag}", ctor(C, R=bad), "R", ">")
        add(f"{c}-R-list", ctor(C, R=[0.02]), "R", "real number")
        add(f"{c}-R-matrix", ctor(C, R=np.eye(1) * 0.02), "R", "real number")
        add(f"{c}-antiwindup-bad", ctor(C, antiwindup="clamp"), "antiwindup", "one of")

    # ---- MRAC only: nu > 0, Gamma > 0 (float, (3,), SPD (3,3)), theta_max (3,) > 0, eps > 0, e0 >= 0,
    #      delta in [0, 1), b > 0, hedge a bool
    M = uv.MRAC
    for bad, tag in ((0.0, "zero"), (-1e-3, "neg"), (NAN, "nan"), ("1e-3", "str")):
        add(f"MRAC-nu-{tag}", ctor(M, nu=bad), "nu", ">" if tag != "str" else "real number")
    for bad, tag, tok in ((0.0, "zero", ">"), (-10.0, "neg", ">"), (NAN, "nan", ">"), ("big", "str", "real number"),
                          ((1e3, 1e6), "shape2", "shape"), ((1e3, -1e6, 1e7), "negdiag", ">"),
                          (np.ones((3, 4)), "shape34", "shape"), ([[1, 2, 0], [0, 1, 0], [0, 0, 1]], "nonsym", ">"),
                          (None, "None", "real number"), ((1e3, "big", 1e7), "str-element", "array")):
        add(f"MRAC-Gamma-{tag}", ctor(M, Gamma=bad), "Gamma", tok)
    for bad, tag, tok in (((2.0, 60.0), "shape2", "shape"), ((0.0, 60.0, 40.0), "zero", ">"),
                          ((-2.0, 60.0, 40.0), "neg", ">"), ((2.0, NAN, 40.0), "nan", "finite"),
                          ("2", "str", "array"), (2.0, "scalar", "shape")):
        add(f"MRAC-theta_max-{tag}", ctor(M, theta_max=bad), "theta_max", tok)
    for g, bad, tag, tok in (("eps", 0.0, "zero", ">"), ("eps", -0.1, "neg", ">"), ("e0", -1e-3, "neg", ">="),
                             ("e0", NAN, "nan", ">="), ("delta", 1.0, "one", "in ["), ("delta", -0.5, "neg", "in ["),
                             ("b", 0.0, "zero", ">"), ("b", -0.08, "neg", ">"), ("b", "0.08", "str", "real number"),
                             ("hedge", "no", "str", "bool"), ("hedge", None, "None", "bool")):
        add(f"MRAC-{g}-{tag}", ctor(M, **{g: bad}), g, tok)

    # ---- mrac_design(b, Q, R, nu, Q0)
    D = uv.mrac_design
    for bad, tag in ((0.0, "zero"), (-1.0, "neg"), (NAN, "nan"), ("0.08", "str")):
        add(f"mrac_design-b-{tag}", (lambda b: lambda: D(b=b))(bad), "b", ">" if tag != "str" else "real number")
        add(f"mrac_design-nu-{tag}", (lambda b: lambda: D(nu=b))(bad), "nu", ">" if tag != "str" else "real number")
    add("mrac_design-R-zero", lambda: D(R=0.0), "R", ">")
    add("mrac_design-Q-shape", lambda: D(Q=np.eye(2)), "Q", "shape")
    add("mrac_design-Q0-shape", lambda: D(Q0=np.eye(2)), "Q0", "shape")
    add("mrac_design-Q0-nan", lambda: D(Q0=np.full((3, 3), NAN)), "Q0", "finite")
    add("mrac_design-Q0-nonsym", lambda: D(Q0=[[0, 1, 0], [0, 0, 0], [0, 0, 0]]), "Q0", "symmetric")
    add("mrac_design-Q0-negdef", lambda: D(Q0=-1e4 * np.eye(3)), "Q0", "semidefinite")
    add("lqr_gain-b-zero", lambda: uv.lqr_gain(0.0), "b", ">")

    # ---- proj(theta, y, theta_max, eps, variant)
    for bad, tag, tok in ((np.array([2.0, 0.0, 40.0]), "zero", ">"), (np.array([2.0, -60.0, 40.0]), "neg", ">"),
                          (np.array([2.0, NAN, 40.0]), "nan", "finite"), (np.array([2.0, 60.0]), "shape", "shape"),
                          ("2", "str", "array")):
        add(f"proj-theta_max-{tag}", proj(theta_max=bad), "theta_max", tok)
    add("proj-eps-zero", proj(eps=0.0), "eps", ">")
    add("proj-eps-neg", proj(eps=-0.1), "eps", ">")
    add("proj-variant-bad", proj(variant="printed"), "variant", "'notes'")
    add("proj-y-shape", proj(y=np.ones(2)), "y", "shape")

    # ---- simulate(controller, plant, reference, t_final, Ts, x0, substeps, record_every)
    for bad, tag in ((0.0, "zero"), (-1.0, "neg"), (NAN, "nan"), (INF, "inf")):
        add(f"simulate-t_final-{tag}", sim(t_final=bad), "t_final", ">")
    add("simulate-t_final-below-Ts", sim(t_final=0.001), "t_final", ">=")
    add("simulate-t_final-str", sim(t_final="20"), "t_final", "real number")
    add("simulate-t_final-list", sim(t_final=[20.0]), "t_final", "real number")
    for bad, tag in ((0.0, "zero"), (-0.01, "neg"), (NAN, "nan")):
        add(f"simulate-Ts-{tag}", sim(Ts=bad), "Ts", ">")
    add("simulate-Ts-mismatch", sim(Ts=0.02), "Ts", "equal")
    add("simulate-Ts-str", sim(Ts="0.01"), "Ts", "real number")
    for bad, tag, tok in (((0.0,), "len1", "pair"), ((0.0, 0.0, 0.0), "len3", "pair"), (0.0, "scalar", "pair"),
                          ("00", "str", "pair"), (None, "None", "pair"), ((NAN, 0.0), "nan-p", "finite"),
                          ((0.0, INF), "inf-v", "finite"), (([0.0, 1.0], 0.0), "array-for-scalar-plant", "shape"),
                          ((0.0, "fast"), "str-v", "real number"), ({"p": 0.0, "v": 0.0}, "dict", "pair")):
        add(f"simulate-x0-{tag}", sim(x0=bad), "x0", tok)
    for bad, tag, tok in ((NAN, "nan", "finite"), (INF, "inf", "finite"), ("1", "str", "real number"),
                          ([1.0, 2.0], "list", "real number"), (None, "None", "real number"),
                          (lambda t: NAN, "callable-nan", "finite"), (lambda t: "far", "callable-str", "real number"),
                          (lambda t: [1.0, 2.0], "callable-vector", "scalar"),
                          (lambda: 1.0, "callable-no-arg", "real number")):
        add(f"simulate-reference-{tag}", sim(reference=bad), "reference", tok)
    for g in ("substeps", "record_every"):
        for bad, tag in ((0, "zero"), (-1, "neg"), (1.5, "float"), ("2", "str"), (True, "bool"), (NAN, "nan")):
            add(f"simulate-{g}-{tag}", sim(**{g: bad}), g, ">=")
    add("simulate-record_every-None", sim(record_every=None), "record_every", ">=")    # substeps=None: automatic
    add("simulate-controller-wrong", lambda: uv.simulate("PID", NOM), "controller", "PID")
    add("simulate-plant-wrong", lambda: uv.simulate(uv.PID(NOM), {"m": 10.0}), "plant", "VehicleParams")
    add("simulate-batch-x0-length", lambda: uv.simulate(uv.PID(NOM), NOM.corners(), x0=(np.zeros(3), 0.0),
                                                        t_final=0.1), "x0", "shape")

    # ---- StepMetrics threshold in (0, 1), via res.metrics(threshold)
    for bad, tag in ((0.0, "zero"), (1.0, "one"), (-0.02, "neg"), (NAN, "nan"), (2.0, "two")):
        add(f"metrics-threshold-{tag}", metrics(bad), "threshold", "in (")
    add("metrics-threshold-str", metrics("2%"), "threshold", "real number")
    add("metrics-threshold-list", metrics([0.02]), "threshold", "real number")

    # ---- square_wave(amplitude, period, offset)
    for bad, tag in ((0.0, "zero"), (-20.0, "neg"), (NAN, "nan")):
        add(f"square_wave-period-{tag}", (lambda b: lambda: uv.square_wave(1.0, b))(bad), "period", ">")
    add("square_wave-amplitude-nan", lambda: uv.square_wave(NAN), "amplitude", "finite")
    add("square_wave-offset-str", lambda: uv.square_wave(1.0, 20.0, "0"), "offset", "real number")
    return R


@pytest.mark.parametrize("call, name, token", rows())
def test_bad_input_names_the_parameter_and_its_range(call, name, token):
    with pytest.raises((ValueError, TypeError)) as info:
        call()
    msg = str(info.value)
    assert re.search(rf"(?<![\w]){re.escape(name)}(?!\w)", msg), f"{name!r} not named in: {msg}"
    assert token in msg, f"range token {token!r} missing in: {msg}"


def test_the_table_covers_every_public_callable():
    """Adding a public function without a row here should be a conscious decision."""
    covered = {"VehicleParams", "PID", "Backstepping", "FeedbackLinearization", "SlidingMode", "LQR", "MRAC",
               "mrac_design", "lqr_gain", "proj", "simulate", "square_wave"}
    not_user_facing = {"Controller", "MRACDesign", "SimResult", "SimulationDiverged", "StepMetrics",
                       "step_metrics", "dead_zone", "sat", "CONTROLLERS", "plotting", "widgets", "exercises",
                       "analysis"}
    assert set(uv.__all__) <= covered | not_user_facing, set(uv.__all__) - covered - not_user_facing


# ---------------------------------------------------------------------------
# exercises.check never raises, whatever the student types
# ---------------------------------------------------------------------------
class Weird:
    def __float__(self):
        raise RuntimeError("no float for you")

    def __iter__(self):
        raise RuntimeError("no iteration either")

    def __str__(self):
        raise RuntimeError("and no str")


ANSWERS = [1, -1.5, 0, NAN, INF, -INF, 1e308 * 10, 10 ** 400, 1 + 2j, True, "", "   ", "1.2.3", "alpha*", "k_p**",
           "alpha k_p", "1/0", "x" * 500, "<b>bold</b>", "import os", "__import__('os')", "lambda: 1", [], [1, 2],
           [[1], [2, 3]], (1.0, "a"), {"PID", 3}, {"a": 1}, set(), np.array([]), np.array([NAN, 1.0]),
           np.ones((2, 2)), np.float64(3.0), object(), Weird(), print, type, Ellipsis, None, b"bytes", range(3)]


def _sympy_answers():
    import sympy as sp
    a, k = sp.symbols("alpha k_p", real=True)
    return [a * k, a / 0, sp.zoo, sp.nan, sp.Matrix([1, 2]), sp.Eq(a, k), sp.Symbol("alpha") * sp.Symbol("k_p"),
            sp.oo * a]


@pytest.mark.parametrize("name", sorted(uv.exercises.EXERCISES) + ["no-such-exercise", ""])
def test_check_never_raises_whatever_the_answer(name):
    for answer in ANSWERS + _sympy_answers():
        fb = uv.exercises.check(name, answer)
        assert fb.status in uv.exercises.STATUSES, (name, answer)
        assert str(fb) and repr(fb) and fb._repr_html_()


@pytest.mark.parametrize("name", [None, 3, ["pid-ki-max"], {"pid-ki-max": 1}, ("pid-ki-max",)],
                         ids=["None", "int", "list", "dict", "tuple"])
def test_check_never_raises_whatever_the_exercise_name(name):
    fb = uv.exercises.check(name, 1.0)
    assert fb.status == "incorrect"
    assert str(fb)


def test_check_feedback_html_escapes_what_the_student_typed():
    """The hint echoes parts of the answer; rendered as HTML it must not become markup."""
    fb = uv.exercises.check("model-hold-thrust", "<img src=x onerror=alert(1)>")
    assert fb.status == "incorrect"
    assert "<img" not in fb._repr_html_()
    assert html.escape("<img") in fb._repr_html_() or "img" not in fb._repr_html_()
