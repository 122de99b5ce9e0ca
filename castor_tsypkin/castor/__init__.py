"""The flexible castor of the paper: parameters, paper cases, symbolic model, linear part.

>>> from castor_tsypkin.castor import paper_case
>>> round(paper_case(5).t_prime, 5)
0.07679
"""
from .cases import FIG7_ROWS, FIG10, PAPER_CASES, initial_condition, paper_case
from .model import LinearPart, control_coefficients, linear_part
from .parameters import PARAMETER_DOCS, PARAMETER_UNITS, CastorParameters

# the sympy derivation is imported on first use: sympy takes ~0.8 s to import, and
# nothing but ``derive`` needs it at run time (the numbers come from ``_numeric``)
_LAZY = {"CastorDerivation": "symbolic", "derive_model": "symbolic"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["CastorParameters", "PARAMETER_UNITS", "PARAMETER_DOCS", "paper_case", "PAPER_CASES",
           "FIG7_ROWS", "FIG10", "initial_condition", "derive_model", "CastorDerivation",
           "LinearPart", "linear_part", "control_coefficients"]
