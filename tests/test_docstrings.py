"""Every public parameter is documented (as python-control's ``docstrings_test.py`` checks for its API).

For each public class and function of ``uuvlib`` (``uuvlib.__all__``), every parameter of its
signature must be named in its docstring's ``Parameters`` section (for a class, the class docstring
documents ``__init__``), and nothing documented there may be missing from the signature.
"""

import dataclasses
import inspect
import re

import pytest

import uuvlib as uv

PUBLIC = [name for name in uv.__all__ if name not in uv._LAZY and name != "CONTROLLERS"
          and (inspect.isclass(getattr(uv, name)) or inspect.isfunction(getattr(uv, name)))]
SKIP_PARAMS = {"self", "cls", "args", "kwargs", "changes"}


def _documented(doc, section="Parameters"):
    """Names in a numpydoc section: lines ``name : ...`` or ``a, b : ...`` at the section's indent."""
    m = re.search(section + r"\n-+\n(.*?)(\n\n[A-Z][a-z]+\n-+\n|\Z)", doc, re.S)
    if not m:
        return set()
    names = set()
    for line in m.group(1).splitlines():
        mm = re.match(r"^([A-Za-z_]\w*(?:\s*,\s*[A-Za-z_]\w*)*)\s*:", line)
        if mm:
            names.update(n.strip() for n in mm.group(1).split(","))
    return names


def _signature_params(obj):
    fn = obj.__init__ if inspect.isclass(obj) else obj
    return [p for p in inspect.signature(fn).parameters if p not in SKIP_PARAMS]


@pytest.mark.parametrize("name", PUBLIC)
def test_every_public_parameter_is_documented(name):
    obj = getattr(uv, name)
    params = _signature_params(obj)
    if not params:
        return
    doc = inspect.getdoc(obj) or ""
    documented = _documented(doc)
    if dataclasses.is_dataclass(obj):          # a record documents its fields as Attributes
        documented |= _documented(doc, "Attributes")
    missing = [p for p in params if p not in documented]
    assert not missing, f"{name}: parameters not in its docstring's Parameters section: {missing}"
    extra = documented - set(params) - {"x", "r"}
    assert not extra, f"{name}: documents parameters it does not take: {sorted(extra)}"


def test_the_check_sees_every_public_callable():
    # the test above is not vacuous: it covers the controllers, simulate and the design functions
    for name in ("PID", "Backstepping", "FeedbackLinearization", "SlidingMode", "LQR", "MRAC", "simulate",
                 "mrac_design", "lqr_gain", "proj", "dead_zone", "VehicleParams", "step_metrics"):
        assert name in PUBLIC
