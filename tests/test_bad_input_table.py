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
        for bad, tag in ((0.0, "zero"), (-0.01, "neg"), (NAN, "nan"), (INF, "inf"), (1e308, "huge"), (11.0, "above"),
                         (1e-7, "below")):
            add(f"{c}-Ts-{tag}", (lambda C, b: lambda: C(NOM, Ts=b))(C, bad), "Ts", "in [1e-06, 10] s")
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
                g, "in [1e-100, 1e+100]" if tag != "str" else "real number")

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
    for g, bad, tag, tok in (("eps", 0.0, "zero", "in [1e-12, 1e+12]"), ("eps", -0.1, "neg", "in [1e-12, 1e+12]"),
                             ("eps", 1e300, "huge", "in [1e-12, 1e+12]"), ("e0", -1e-3, "neg", ">="),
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
    add("proj-eps-zero", proj(eps=0.0), "eps", "in [1e-12, 1e+12]")
    add("proj-eps-neg", proj(eps=-0.1), "eps", "in [1e-12, 1e+12]")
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
    for bad, tag in ((None, "None"), (1, "int"), ("no", "str")):
        add(f"simulate-signals-{tag}", sim(signals=bad), "signals", "True")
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


# ---------------------------------------------------------------------------
# Issue 23: the raw errors and silent accepts an adversarial pass still found.  Each row: the call, the
# exception class, the parameter the message must name, and a token of its allowed range.  The "before"
# of each row (what a student saw) is in the comment.
# ---------------------------------------------------------------------------
BATCH = NOM.corners()


def _set(obj, name, value):
    return lambda: setattr(obj, name, value)


def _pid_result():
    return uv.simulate(uv.PID(NOM), NOM, 1.0, t_final=1.0)


def _roa(**kw):
    args = dict(ctrl=uv.PID(NOM), truth=NOM, e0=[1.0], v0=[0.0], t_final=1.0, window=0.5)
    args.update(kw)
    return lambda: uv.analysis.region_of_attraction(**args)


ISSUE_23 = [
    # batch[True]: "only 0-dimensional arrays can be converted to Python scalars"
    ("batch-index-bool", lambda: BATCH[True], IndexError, "vehicle index", "integer in [-16, 15]"),
    ("batch-index-float", lambda: BATCH[1.0], IndexError, "vehicle index", "integer in [-16, 15]"),
    ("batch-index-array", lambda: BATCH[np.array([1])], IndexError, "vehicle index", "integer in [-16, 15]"),
    # drag('a'): "could not convert string to float: 'a'"
    ("drag-str", lambda: NOM.drag("a"), TypeError, "v", "real number"),
    ("drag-nan", lambda: NOM.drag(NAN), ValueError, "v", "finite"),
    ("drag-overflow", lambda: NOM.drag(1e80), ValueError, "v", "1e75 m/s"),
    ("drag-batch-shape", lambda: BATCH.drag(np.ones(3)), ValueError, "v", "(16,)"),
    ("equilibrium_thrust-str", lambda: NOM.equilibrium_thrust("fast"), TypeError, "v_c", "real number"),
    # sat(5, None): "'<' not supported between instances of 'NoneType' and 'int'"
    ("sat-limit-None", lambda: uv.sat(5, None), TypeError, "limit", ">= 0"),
    ("sat-limit-nan", lambda: uv.sat(5, NAN), ValueError, "limit", ">= 0"),
    ("sat-u-str", lambda: uv.sat("5", 1.0), TypeError, "u", "real number"),
    ("sat-u-nan", lambda: uv.sat(NAN, 1.0), ValueError, "u", "not NaN"),
    ("sat-shapes", lambda: uv.sat([1.0, 2.0], [1.0, 2.0, 3.0]), ValueError, "limit", "broadcast"),
    # proj(..., theta_max=1e-200): ZeroDivisionError
    ("proj-theta_max-tiny", proj(theta_max=1e-200), ValueError, "theta_max", "in [1e-100, 1e+100]"),
    ("proj-theta_max-huge", proj(theta_max=1e200), ValueError, "theta_max", "in [1e-100, 1e+100]"),
    ("proj-eps-tiny", proj(eps=1e-300), ValueError, "eps", "in [1e-12, 1e+12]"),
    ("proj-overflow", proj(theta=np.full(3, 1e200), theta_max=np.full(3, 1e-50)), ValueError, "theta", "overflows"),
    ("MRAC-theta_max-tiny", ctor(uv.MRAC, theta_max=(1e-200, 60.0, 40.0)), ValueError, "theta_max", "in [1e-100"),
    # region_of_attraction(e0="a"): "could not convert string to float"; e0=[nan] named "x0[0] (p0)"
    ("roa-e0-str", _roa(e0="a"), TypeError, "e0", "1-D array"),
    ("roa-e0-nan", _roa(e0=[NAN]), ValueError, "e0", "finite"),
    ("roa-e0-empty", _roa(e0=[]), ValueError, "e0", "non-empty"),
    ("roa-v0-2d", _roa(v0=[[0.0]]), ValueError, "v0", "dimension"),
    ("roa-v0-inf", _roa(v0=[INF]), ValueError, "v0", "finite"),
    ("roa-window", _roa(window=2.0), ValueError, "window", "in (0, 1]"),
    ("roa-tol", _roa(tol=0.0), ValueError, "tol", "> 0"),
    ("roa-t_final", _roa(t_final="long"), TypeError, "t_final", "real number"),
    ("roa-ctrl", _roa(ctrl=uv.LQR(NOM)), TypeError, "ctrl", "LQR and MRAC are not covered"),
    ("roa-truth", _roa(truth={"m": 10.0}), TypeError, "truth", "VehicleParams"),
    # VehicleParams.sample(10**12): "Unable to allocate 29.1 TiB"
    ("sample-too-many", lambda: uv.VehicleParams.sample(10 ** 12), MemoryError, "sample(n=1000000000000)",
     "TiB and"),
    # seeds: numpy's "SeedSequence expects int..." without the name; True taken as 1
    ("perturbed-seed-str", lambda: NOM.perturbed(seed="abc"), TypeError, "seed", "integer >= 0"),
    ("perturbed-seed-float", lambda: NOM.perturbed(seed=1.5), TypeError, "seed", "integer >= 0"),
    ("perturbed-seed-bool", lambda: NOM.perturbed(seed=True), TypeError, "seed", "integer >= 0"),
    ("perturbed-seed-neg", lambda: NOM.perturbed(seed=-1), ValueError, "seed", "integer >= 0"),
    ("sample-seed-object", lambda: uv.VehicleParams.sample(3, seed=object()), TypeError, "seed", "integer >= 0"),
    # mrac_design(nu=1e-300): a wrong P_nu returned silently (or a raw LinAlgError); Q=1e308: LinAlgError;
    # Q0=1e300 I: "nu = 0.001 is too small" (blamed nu) or a wrong design
    ("mrac_design-nu-tiny", lambda: uv.mrac_design(nu=1e-300), ValueError, "nu", ">= 1e-10"),
    ("MRAC-nu-tiny", ctor(uv.MRAC, nu=1e-300), ValueError, "nu", ">= 1e-10"),
    ("mrac_design-Q-huge", lambda: uv.mrac_design(Q=np.diag([1e308, 0.0, 1e308])), ValueError, "Q", "<= 1e+100"),
    ("lqr_gain-Q-huge", lambda: uv.lqr_gain(0.08, Q=[1e308, 0.0, 1e308]), ValueError, "Q", "<= 1e+100"),
    ("mrac_design-Q0-huge", lambda: uv.mrac_design(Q0=1e300 * np.eye(3)), ValueError, "Q0", "<= 1e+10"),
    # plot_step(panels=(..., "theta_hat")) on a PID run: KeyError: 'theta_hat'
    ("plot_step-theta_hat-on-PID", lambda: uv.plotting.plot_step(_pid_result(), panels=("p", "theta_hat")),
     ValueError, "panels", "p, v, thrust, integrator, e"),
    ("plot_step-s-on-PID", lambda: uv.plotting.plot_step(_pid_result(), panels=("s",)), ValueError, "panels", "'s'"),
    ("plot_step-not-a-result", lambda: uv.plotting.plot_step({"p": [0.0]}), TypeError, "result", "SimResult"),
    # ideal_theta / lyapunov: AttributeError 'str' object has no attribute 'b'; numpy's broadcast error
    ("ideal_theta-truth", lambda: uv.MRAC(NOM).ideal_theta("x"), TypeError, "truth", "VehicleParams"),
    ("lyapunov-truth", lambda: uv.MRAC(NOM).lyapunov(None, np.zeros(3), np.zeros(3)), TypeError, "truth",
     "VehicleParams"),
    ("lyapunov-e-str", lambda: uv.MRAC(NOM).lyapunov(NOM, "e", np.zeros(3)), TypeError, "e", "length 3"),
    ("lyapunov-e-shape", lambda: uv.MRAC(NOM).lyapunov(NOM, np.zeros(2), np.zeros(3)), ValueError, "e", "length 3"),
    ("lyapunov-theta_hat-nan", lambda: uv.MRAC(NOM).lyapunov(NOM, np.zeros(3), [NAN, 0, 0]), ValueError,
     "theta_hat", "finite"),
    ("lyapunov-batch-n", lambda: uv.MRAC(NOM).lyapunov(BATCH, np.zeros((3, 3)), np.zeros((3, 3))), ValueError,
     "e", "n = 16"),
    ("lyapunov-mismatch", lambda: uv.MRAC(NOM).lyapunov(NOM, np.zeros((4, 3)), np.zeros((5, 3))), ValueError,
     "theta_hat", "matching shapes"),
    # the theta_hat setter took 1e9, outside the projection bounds
    ("theta_hat-outside", _set(uv.MRAC(NOM), "theta_hat", [1e9, 0.0, 0.0]), ValueError, "theta_hat",
     "|theta_hat_i| <= theta_max_i"),
    ("theta_hat-just-outside", _set(uv.MRAC(NOM), "theta_hat", [0.0, -60.001, 0.0]), ValueError, "theta_hat",
     "|theta_hat_i| <= theta_max_i"),
    ("theta_hat-3d", _set(uv.MRAC(NOM), "theta_hat", np.zeros((2, 2, 3))), ValueError, "theta_hat", "(n, 3)"),
    # derived design attributes could be assigned while the compiled law kept the old value
    *[(f"{type(c).__name__}.{a}-assigned", _set(c, a, 0.1), AttributeError, f"{type(c).__name__}.{a}",
       "replace(") for c, attrs in ((uv.SlidingMode(NOM), ("alpha_min", "m_max", "mu1_max", "mu2_max")),
                                    (uv.LQR(NOM), ("K",)), (uv.MRAC(NOM), ("K", "design", "kappa", "b", "_g")),
                                    (uv.PID(NOM), ("_g",))) for a in attrs],
    ("SlidingMode.alpha_min-deleted", lambda: delattr(uv.SlidingMode(NOM), "alpha_min"), AttributeError,
     "SlidingMode.alpha_min", "replace("),
    ("PID.kp-deleted", lambda: delattr(uv.PID(NOM), "kp"), AttributeError, "PID.kp", "replace(kp="),
    # found by this session's sweep of odd values over the same functions (raw errors before)
    ("sample-n-bigint", lambda: uv.VehicleParams.sample(10 ** 400), ValueError, "n", "<= 1e+15"),
    ("dead_zone-e_norm-str", lambda: uv.dead_zone("a", 0.01, 0.5), TypeError, "e_norm", ">= 0"),
    ("dead_zone-e_norm-neg", lambda: uv.dead_zone(-1.0, 0.01, 0.5), ValueError, "e_norm", ">= 0"),
    ("drag_slope-params", lambda: uv.analysis.drag_slope(None, 1.0), TypeError, "params", "VehicleParams"),
    ("drag_slope-v-str", lambda: uv.analysis.drag_slope(NOM, "a"), TypeError, "v", "real number"),
    ("step_metrics-result", lambda: uv.step_metrics([1.0, 2.0]), TypeError, "result", "SimResult"),
    ("peak_to_peak-result", lambda: uv.metrics.peak_to_peak(None), TypeError, "result", "SimResult"),
    ("peak_to_peak-signal-array", lambda: uv.metrics.peak_to_peak(_pid_result(), 0.25, np.ones(2)), ValueError,
     "signal", "one of 'p'"),
    ("tail_peak_to_peak-result", lambda: uv.analysis.tail_peak_to_peak("run"), TypeError, "result", "SimResult"),
    ("tail_peak_to_peak-window-bigint", lambda: uv.analysis.tail_peak_to_peak(_pid_result(), 10 ** 400), ValueError,
     "window", "t_final = 1 s"),
    ("plot_step-panels-nested", lambda: uv.plotting.plot_step(_pid_result(), panels=[["p"]]), TypeError, "panels",
     "strings"),
    ("rho_of-str", lambda: uv.SlidingMode(NOM).rho_of("fast"), TypeError, "v", "real number"),
    ("from_natural_frequency-omega_n-huge", lambda: uv.FeedbackLinearization.from_natural_frequency(NOM, omega_n=1e308),
     ValueError, "omega_n", "in [1e-100, 1e+100]"),
    ("from_natural_frequency-omega_n-tiny", lambda: uv.FeedbackLinearization.from_natural_frequency(NOM, omega_n=1e-320),
     ValueError, "omega_n", "in [1e-100, 1e+100]"),
    ("update-r-inf", lambda: uv.PID(NOM).update((0.0, 0.0), INF), ValueError, "r", "in [-1e+09, 1e+09] m"),
    ("update-r-huge", lambda: uv.PID(NOM).update((0.0, 0.0), 1e308), ValueError, "r", "in [-1e+09, 1e+09] m"),
    ("update-p-nan", lambda: uv.LQR(NOM).update((NAN, 0.0), 0.0), ValueError, "x[0] (p)", "in [-1e+09, 1e+09] m"),
    ("update-v-array-huge", lambda: uv.MRAC(NOM).update((np.zeros(2), np.array([0.0, 1e7])), 0.0), ValueError,
     "x[1] (v)", "in [-1e+06, 1e+06] m/s"),
    ("roa-e0-huge", _roa(e0=[1e308]), ValueError, "e0", "in [-1e9, 1e9]"),
    ("roa-v0-too-fast", _roa(v0=[1e5]), ValueError, "v0", "cannot be simulated"),
]


@pytest.mark.parametrize("call, exc, name, token", [r[1:] for r in ISSUE_23], ids=[r[0] for r in ISSUE_23])
def test_issue_23_bad_input_names_the_parameter_and_its_range(call, exc, name, token):
    with pytest.raises(exc) as info:
        call()
    msg = str(info.value)
    assert re.search(rf"(?<![\w]){re.escape(name)}(?!\w)", msg), f"{name!r} not named in: {msg}"
    assert token in msg, f"range token {token!r} missing in: {msg}"


def test_issue_23_values_at_the_edges_of_the_ranges_are_still_accepted():
    assert uv.sat(np.inf, 2.0) == 2.0 and uv.sat(-3.0, np.inf) == -3.0 and isinstance(uv.sat(3, 2), float)
    np.testing.assert_array_equal(uv.sat([-np.inf, 1.0, 60.0], 50.0), [-50.0, 1.0, 50.0])
    assert BATCH[np.int64(-1)] == BATCH[15] and BATCH.drag(np.ones(16)).shape == (16,)
    assert NOM.perturbed(seed=np.array(3)) == NOM.perturbed(seed=3) == NOM.perturbed(seed=np.int64(3))
    assert NOM.perturbed(seed=np.random.default_rng(3)) == NOM.perturbed(seed=3)
    assert uv.proj(np.array([1e100, 0.0, 0.0]), np.ones(3), theta_max=np.full(3, 1e100)).shape == (3,)
    assert uv.MRAC(NOM, Ts=10.0).Ts == 10.0 and uv.PID(NOM, Ts=1e-6).Ts == 1e-6
    assert np.all(np.isfinite(uv.mrac_design(nu=1e-10).P_nu)) and np.all(np.isfinite(uv.mrac_design(nu=1e300).P_nu))
    assert np.all(np.isfinite(uv.mrac_design(Q0=1e10 * np.eye(3)).L_nu))
    m = uv.MRAC(NOM)
    m.theta_hat = -m.theta_max                       # on the bound is inside
    np.testing.assert_array_equal(m.theta_hat, -m.theta_max)
    w = float(NOM.max_speed)
    for answer in (w, [w], (w,), np.array([w]), np.array(w), f"{w!r}"):
        assert uv.exercises.check("model-max-speed", answer).correct, answer


def test_sample_refuses_before_allocating():
    """The refusal names the memory it would need, and nothing near it is allocated first."""
    import tracemalloc
    tracemalloc.start()
    try:
        with pytest.raises(MemoryError, match=r"would need 116\.4 TiB"):
            uv.VehicleParams.sample(10 ** 12)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 10 * 2 ** 20, peak


def test_a_wrong_riccati_solution_is_detected_not_returned(monkeypatch):
    """mrac_design with nu = 1e-300 returned a P_nu with residual 1.0; the residual of (9) is now checked."""
    import control as ct

    from uuvlib import mrac

    def wrong(A, B, Q, R):          # what the solver returned there: a finite, plausible-looking, wrong P
        return np.eye(3), None, None

    mrac._mrac_cached.cache_clear()
    monkeypatch.setattr(ct, "care", wrong)
    with pytest.raises(ValueError, match=r"could not be solved reliably \(relative residual"):
        uv.mrac_design(nu=0.0123)
    monkeypatch.undo()
    mrac._mrac_cached.cache_clear()
    assert np.all(np.isfinite(uv.mrac_design(nu=0.0123).P_nu))


def test_designs_at_absurd_weights_leak_no_warning():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for call in (lambda: uv.lqr_gain(1e300), lambda: uv.lqr_gain(0.08, Q=[1e100, 0, 0]),
                     lambda: uv.mrac_design(Q=np.diag([1e100, 0.0, 1e100])), lambda: uv.mrac_design(nu=1e-10),
                     lambda: uv.mrac_design(Q0=1e10 * np.eye(3), nu=1e-10)):
            try:
                call()
            except ValueError:
                pass


def test_a_refused_derived_attribute_leaves_design_and_prediction_consistent():
    """Issue 23: SlidingMode.alpha_min = ... changed rho_of(0) and steady_state_error (0.409 m -> NaN) while the
    compiled law kept the old value; now it is refused, and the prediction still matches the run."""
    truth = NOM.replace(v_c=0.5)
    ctrl = uv.SlidingMode(NOM)
    rho0, e_pred = ctrl.rho_of(0.0), ctrl.steady_state_error(truth)
    with pytest.raises(AttributeError, match=r"replace\(spread="):
        ctrl.alpha_min = 0.1
    assert ctrl.rho_of(0.0) == rho0 and ctrl.steady_state_error(truth) == e_pred
    res = uv.simulate(ctrl, truth, 1.0, t_final=60.0)
    assert res.e[-1] == pytest.approx(e_pred, abs=1e-3)
    # a subclass may still keep attributes of its own, set after construction
    class Counting(uv.PID):
        def update(self, x, r):
            self.calls = getattr(self, "calls", 0) + 1
            return super().update(x, r)
    c = Counting(NOM)
    c.update((0.0, 0.0), 1.0)
    c.update((0.0, 0.0), 1.0)
    assert c.calls == 2


def test_nested_answers_are_refused_not_unwrapped():
    """exercises.check("model-max-speed", [[1]]) was graded correct (nested lists unwrapped)."""
    w = float(NOM.max_speed)
    for answer in ([[w]], [(w,)], np.array([[w]]), [np.array([w])]):
        assert uv.exercises.check("model-max-speed", answer).status == "refused", answer
    star = uv.exercises.EXERCISES["mrac-ideal-theta"].value()
    t = list(np.asarray(star, dtype=float).ravel())
    assert uv.exercises.check("mrac-ideal-theta", t).correct
    assert uv.exercises.check("mrac-ideal-theta", [[x] for x in t]).correct        # a column is a vector
    for answer in ([[t[0]], t[1], t[2]], np.array(t)[None, None, :], [[t]]):
        assert uv.exercises.check("mrac-ideal-theta", answer).status == "refused", answer


def test_the_table_covers_every_public_callable():
    """Adding a public function without a row here should be a conscious decision."""
    covered = {"VehicleParams", "PID", "Backstepping", "FeedbackLinearization", "SlidingMode", "LQR", "MRAC",
               "mrac_design", "lqr_gain", "proj", "simulate", "square_wave"}
    not_user_facing = {"Controller", "MRACDesign", "SimResult", "SimulationDiverged", "ControllerOutputError", "StepMetrics",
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


@pytest.mark.parametrize("name", sorted(uv.exercises.EXERCISES))
def test_check_never_raises_whatever_the_answer(name):
    for answer in ANSWERS + _sympy_answers():
        fb = uv.exercises.check(name, answer)
        assert fb.status in uv.exercises.STATUSES, (name, answer)
        assert str(fb) and repr(fb) and fb._repr_html_()


@pytest.mark.parametrize("name", [None, 3, ["pid-ki-current"], {"pid-ki-current": 1}, ("pid-ki-current",)],
                         ids=["None", "int", "list", "dict", "tuple"])
def test_an_exercise_name_that_is_not_a_string_is_a_type_error_naming_name(name):
    """Issue 23: a wrong exercise name was graded "incorrect", as if the answer were wrong."""
    with pytest.raises(TypeError, match=r"^name must be the name of an exercise, a str"):
        uv.exercises.check(name, 1.0)


@pytest.mark.parametrize("typed, closest", [("model-max-sped", "model-max-speed"), ("pid_ki_current", "pid-ki-current"),
                                            ("PID-KI-CURRENT", "pid-ki-current"), ("mrac-ideal-thetta", "mrac-ideal-theta"),
                                            ("lqr-k", "lqr-k1")])
def test_a_misspelled_exercise_name_is_an_error_that_suggests_the_closest(typed, closest):
    with pytest.raises(ValueError) as info:
        uv.exercises.check(typed, 1.0)
    msg = str(info.value)
    assert msg.startswith("name: there is no exercise called") and f"did you mean '{closest}'" in msg, msg


@pytest.mark.parametrize("typed", ["", "no-such-exercise", "zzz"])
def test_an_unknown_exercise_name_lists_every_exercise(typed):
    with pytest.raises(ValueError) as info:
        uv.exercises.check(typed, 1.0)
    assert all(name in str(info.value) for name in uv.exercises.EXERCISES), str(info.value)


def test_check_feedback_html_escapes_what_the_student_typed():
    """The hint echoes parts of the answer; rendered as HTML it must not become markup."""
    fb = uv.exercises.check("model-max-speed", "<img src=x onerror=alert(1)>")
    assert fb.status == "incorrect"
    assert "<img" not in fb._repr_html_()
    assert html.escape("<img") in fb._repr_html_() or "img" not in fb._repr_html_()
