"""Optional dependencies ("extras") of uuvlib, and a clear error when one is missing.

``import uuvlib`` needs only numpy, scipy, python-control, matplotlib and numba. The chapters
need the ``notebooks`` extra (sympy, ipywidgets, ipympl, JupyterLab); the book needs ``book``.
Without them Python says, for example, ``'widget' is not a recognised GUI loop or backend name``
or ``No module named 'ipywidgets'``, which does not say what to install. ``require`` does:

>>> require("notebooks")          # nothing happens when everything is installed
>>> require("notebooks", "not_a_module")
Traceback (most recent call last):
...
ModuleNotFoundError: not_a_module is missing: it comes with uuvlib's 'notebooks' extra. ...
"""

from __future__ import annotations

import importlib.util

#: The importable modules each extra brings (pyproject.toml [project.optional-dependencies]) that
#: code running in this interpreter needs. (``notebooks`` also brings JupyterLab, the front end, which
#: may run from another environment than the kernel: it is not checked here.)
EXTRAS = {
    "notebooks": ("sympy", "ipywidgets", "ipympl"),
    "book": ("sphinx", "myst_nb", "sphinx_book_theme", "jupyter_server_mathjax"),
    "test": ("pytest", "nbval", "hypothesis", "playwright", "nbstripout"),
}


def missing(extra: str, *modules: str) -> list[str]:
    """The ``modules`` (default: all of ``extra``'s) that cannot be imported here."""
    if extra not in EXTRAS:
        raise ValueError(f"extra must be one of {sorted(EXTRAS)}; got {extra!r}")
    return [m for m in (modules or EXTRAS[extra]) if importlib.util.find_spec(m) is None]


def install_hint(extra: str) -> str:
    return (f"Install it into the environment of this kernel, from the course folder:\n"
            f"    pip install -e '.[{extra}]'\n"
            f"(or `pip install 'uuvlib[{extra}]'`), then restart the kernel.")


def require(extra: str, *modules: str) -> None:
    """Raise ModuleNotFoundError naming ``extra`` unless ``modules`` (default: all of it) import.

    Call it before the import that would fail, e.g. at the top of a chapter, before
    ``%matplotlib widget`` (which needs ipympl).
    """
    absent = missing(extra, *modules)
    if absent:
        names = ", ".join(absent)
        verb = "is" if len(absent) == 1 else "are"
        err = ModuleNotFoundError(f"{names} {verb} missing: it comes with uuvlib's '{extra}' extra. "
                                  + install_hint(extra))
        err.name = absent[0]
        raise err
