"""Symbolic derivation of the castor model with sympy: (20) -> (21)-(23) -> (27)-(30) -> (38)-(39).

Nothing here is typed in from the paper's result; it is derived from the equations of
motion (20), with the two corrections that the theory page of the documentation explains:

* the wheel's gravity term in (20b) gets its lever arm ``s``: (20b) is ``s`` times the
  force balance (19a) with the pendulum force ``M_w g theta sin(alpha)`` added, i.e.
  ``M_w s^2 theta'' + M_w s delta'' = -s k delta + s R (mu eps' - theta sin alpha)
  + s M_w g theta sin alpha``.  (As printed, the term is a force added to a moment.)
* the labels of (21) and (22) are swapped: ``theta'' = a delta + b theta + c eps'`` and
  ``delta'' = l delta + m theta + n eps'``.

The paper's coefficient definitions (23) are kept separately in :data:`EQ23` so that a
test can check the derivation against them, and (35) in :data:`EQ35`.

The transfer functions follow the project convention: ``GH(p) = q^T (pI - A)^-1 u`` and
``G(p) = e1^T (pI - A)^-1 u`` (the theta channel), so that ``sigma = -GH eps'`` and
``theta = -G eps'``.  Their denominator ``alpha_1 + alpha_2 p^2 + alpha_3 p^4`` is
``det(pI - A)``, hence monic (``alpha_3 = 1``); G has the even numerator
``beta_1 + beta_2 p^2`` (the paper's ``beta_2 p`` in (38) is a misprint) and GH the cubic
``beta_1 + beta_2 p + beta_3 p^2 + beta_4 p^3`` with ``beta_4 = q^T u``.

:func:`derive_model` runs the derivation once (``functools.lru_cache``);
:meth:`CastorDerivation.numeric` evaluates it for given parameters through functions
compiled once with ``sympy.lambdify``.
"""
from __future__ import annotations

import functools
import math

import sympy as sp

__all__ = ["CastorDerivation", "derive_model", "PARAMETER_SYMBOL_NAMES", "EQ23", "EQ35",
           "numeric_module_source"]

#: names of the parameter symbols, in the order ``numeric`` passes their values;
#: ``alpha`` is in radians and ``t_prime`` is the perpendicular trail t' [m]
PARAMETER_SYMBOL_NAMES = ("I_s", "I_wo", "M_s", "M_w", "k", "alpha", "s", "v", "mu", "R",
                          "g", "h", "t_prime")

_POSITIVE = {"I_s", "I_wo", "M_w", "k", "v", "mu", "R"}
_COEFF_NAMES = ("a", "b", "c", "l", "m", "n", "d", "e")


def _parameter_symbols():
    out = {}
    for nm in PARAMETER_SYMBOL_NAMES:
        if nm in _POSITIVE:
            out[nm] = sp.Symbol(nm, positive=True)
        elif nm == "t_prime":
            out[nm] = sp.Symbol("t'", real=True)
        else:
            out[nm] = sp.Symbol(nm, real=True)
    return out


def _eq23(P):
    """Eq. (23) as the paper prints it (and (25)), in the parameter symbols ``P``."""
    I = P["I_s"] + P["I_wo"]
    sa = sp.sin(P["alpha"])
    a = (P["s"] * P["k"] - P["R"] * sa) / I
    b = ((P["t_prime"] + P["s"]) * P["R"] + P["M_s"] * P["g"] * P["h"]) * sa / I
    c = -(P["t_prime"] + P["s"]) * P["mu"] * P["R"] / I
    l = -P["s"] * a - P["k"] / P["M_w"]
    m = (P["g"] - P["R"] / P["M_w"]) * sa - P["s"] * b
    n = P["mu"] * P["R"] / P["M_w"] - P["s"] * c
    return {"a": a, "b": b, "c": c, "l": l, "m": m, "n": n,
            "d": P["t_prime"] / P["v"], "e": 1 / P["v"]}


def _eq35(P):
    """Eq. (35): ``q^T u = (mu R/v) [1/M_w + (t' + s)^2/(I_s + I_wo)]``."""
    return (P["mu"] * P["R"] / P["v"]) * (1 / P["M_w"] + (P["t_prime"] + P["s"]) ** 2
                                          / (P["I_s"] + P["I_wo"]))


_P = _parameter_symbols()
#: eq. (23) (labels as corrected, see the theory page) and (25), as printed, for checking
EQ23 = _eq23(_P)
#: eq. (35) as printed, for checking
EQ35 = _eq35(_P)


class CastorDerivation:
    """The symbolic castor model, derived from the equations of motion (20).

    Attributes
    ----------
    symbols : dict
        Parameter symbols by name (:data:`PARAMETER_SYMBOL_NAMES`; ``alpha`` in rad).
    coefficient_symbols : dict
        Symbols ``a, b, c, l, m, n, d, e`` of (23) and (25).
    p : sympy.Symbol
        Laplace variable.
    theta, delta, eps, theta_ddot, delta_ddot : sympy.Symbol
        Steering angle [rad], wheel deflection [m], relay output eps' [-] and the two
        accelerations, as they appear in :attr:`equations_of_motion`.
    equations_of_motion : tuple of sympy.Eq
        (20a) and (20b), with the gravity lever arm of (20b) corrected.
    accelerations : dict
        ``{"theta_ddot": ..., "delta_ddot": ...}`` solved from (20), in the parameters.
    coefficients : dict
        ``a ... n`` read off :attr:`accelerations`, plus ``d, e`` of (25), in the parameters.
    A, u, q : sympy.Matrix
        (30) with the misprint fixed, (29) and (28), in the coefficient symbols.
    G, GH : sympy.Expr
        ``G(p) = e1^T (pI - A)^-1 u`` and ``GH(p) = q^T (pI - A)^-1 u`` as rational
        functions of ``p`` in the coefficient symbols.
    H : sympy.Expr
        ``H(p) = GH(p)/G(p)``, the feedback block of the paper's Fig. 8: GH's numerator
        over G's (their common denominator ``det(pI - A)`` cancels).
    alpha_i : tuple
        ``(alpha_1, alpha_2, alpha_3)`` of the common denominator (``alpha_3 = 1``).
    beta_G : tuple
        ``(beta_1, beta_2)``: numerator of G is ``beta_1 + beta_2 p^2``.
    beta_GH : tuple
        ``(beta_1, ..., beta_4)``: numerator of GH is ``sum beta_i p^(i-1)``.
    qTu : sympy.Expr
        ``q^T u`` in the coefficient symbols.
    """

    def __init__(self):
        P = _parameter_symbols()
        self.symbols = P
        self.coefficient_symbols = {nm: sp.Symbol(nm, real=True) for nm in _COEFF_NAMES}
        self.p = sp.Symbol("p")
        th, de, eps = sp.symbols("theta delta epsilon'", real=True)
        thdd, dedd = sp.symbols("thetaddot deltaddot", real=True)
        self.theta, self.delta, self.eps = th, de, eps
        self.theta_ddot, self.delta_ddot = thdd, dedd

        I_s, I_wo, M_s, M_w = P["I_s"], P["I_wo"], P["M_s"], P["M_w"]
        k, al, s, v, mu, R, g, h, tp = (P[x] for x in ("k", "alpha", "s", "v", "mu", "R",
                                                        "g", "h", "t_prime"))
        sa = sp.sin(al)
        friction = R * (mu * eps - th * sa)  # contact-patch force across the wheel (17)
        eq20a = sp.Eq((I_s + I_wo) * thdd,
                      s * k * de - friction * (tp + s) + M_s * g * h * th * sa - R * sa * de)
        # (20b) with the lever arm s on the wheel's gravity term (see the theory page)
        eq20b = sp.Eq(M_w * s ** 2 * thdd + M_w * s * dedd,
                      -s * k * de + s * friction + s * M_w * g * th * sa)
        self.equations_of_motion = (eq20a, eq20b)

        sol = sp.solve([eq20a, eq20b], [thdd, dedd], dict=True)
        if len(sol) != 1:  # pragma: no cover - a structural failure of the derivation
            raise RuntimeError(f"(20) did not give a unique solution: {sol}")
        acc = {"theta_ddot": sp.simplify(sol[0][thdd]), "delta_ddot": sp.simplify(sol[0][dedd])}
        # sympy solves for generic s; the solution must be polynomial in s so that it
        # also holds at s = 0 (case 3), where (20b) degenerates to 0 = 0.
        for nm, expr in acc.items():
            if s in sp.denom(sp.together(expr)).free_symbols:
                raise RuntimeError(f"{nm} has s in a denominator: {expr}")  # pragma: no cover
        self.accelerations = acc

        coeffs = {}
        for nm, var in (("a", de), ("b", th), ("c", eps)):
            coeffs[nm] = sp.simplify(sp.diff(acc["theta_ddot"], var))
        for nm, var in (("l", de), ("m", th), ("n", eps)):
            coeffs[nm] = sp.simplify(sp.diff(acc["delta_ddot"], var))
        for acc_name, names in (("theta_ddot", "abc"), ("delta_ddot", "lmn")):
            rest = sp.simplify(acc[acc_name] - coeffs[names[0]] * de
                               - coeffs[names[1]] * th - coeffs[names[2]] * eps)
            if rest != 0:  # pragma: no cover - would mean (20) is not linear
                raise RuntimeError(f"{acc_name} is not linear in (delta, theta, eps'): {rest}")
        coeffs["d"] = tp / v  # (25)
        coeffs["e"] = 1 / v
        self.coefficients = coeffs

        C = self.coefficient_symbols
        a, b, c, l, m, n, d, e = (C[x] for x in _COEFF_NAMES)
        self.A = sp.Matrix([[0, 1, 0, 0],
                            [b, 0, a, 0],
                            [0, 0, 0, 1],
                            [m, 0, l, 0]])
        self.u = -sp.Matrix([0, c, 0, n])
        self.q = sp.Matrix([1, d, 0, -e])
        self.qTu = sp.expand((self.q.T * self.u)[0, 0])

        p = self.p
        M = p * sp.eye(4) - self.A
        den = sp.expand(M.det())
        adj = M.adjugate()
        e1 = sp.Matrix([1, 0, 0, 0])
        g_num = sp.expand((e1.T * adj * self.u)[0, 0])
        gh_num = sp.expand((self.q.T * adj * self.u)[0, 0])
        self.G = g_num / den
        self.GH = gh_num / den
        # H = GH / G (Fig. 8's feedback block): the common denominator det(pI - A) cancels
        self.H = gh_num / g_num
        self._den_poly = sp.Poly(den, p)
        self._g_poly = sp.Poly(g_num, p)
        self._gh_poly = sp.Poly(gh_num, p)

        dc = [self._den_poly.coeff_monomial(p ** i) for i in range(5)]
        if dc[1] != 0 or dc[3] != 0 or dc[4] != 1:  # pragma: no cover - structural
            raise RuntimeError(f"det(pI - A) is not monic and even: {den}")
        self.alpha_i = (dc[0], dc[2], dc[4])
        gc = [self._g_poly.coeff_monomial(p ** i) for i in range(3)]
        if gc[1] != 0 or self._g_poly.degree() > 2:  # pragma: no cover - structural
            raise RuntimeError(f"numerator of G is not even of degree 2: {g_num}")
        self.beta_G = (gc[0], gc[2])
        self.beta_GH = tuple(self._gh_poly.coeff_monomial(p ** i) for i in range(4))
        self._compiled = None

    # ------------------------------------------------------------------ helpers
    def physical(self, expr):
        """``expr`` with the coefficient symbols replaced by their parameter expressions."""
        C = self.coefficient_symbols
        return sp.sympify(expr).subs({C[nm]: self.coefficients[nm] for nm in _COEFF_NAMES})

    def lambdify(self, exprs):
        """Compile ``exprs`` to a numpy function of the parameter values.

        The function takes the values in the order of :data:`PARAMETER_SYMBOL_NAMES`.

        Raises
        ------
        ValueError
            If a free symbol other than the parameter symbols is left in ``exprs``
            (the message names it), since lambdify would otherwise fail late or
            silently bind a wrong value.
        """
        exprs = [sp.sympify(x) for x in exprs]
        allowed = set(self.symbols.values())
        free = set().union(*(x.free_symbols for x in exprs)) if exprs else set()
        stray = sorted((str(x) for x in free - allowed))
        if stray:
            raise ValueError(
                f"symbolic-to-numeric hand-off: stray symbol(s) {', '.join(stray)} left in "
                f"the model expressions; only the parameters "
                f"{', '.join(PARAMETER_SYMBOL_NAMES)} may remain")
        args = [self.symbols[nm] for nm in PARAMETER_SYMBOL_NAMES]
        return sp.lambdify(args, exprs, modules="math")

    def _numeric_exprs(self):
        ph = self.physical
        coeff = [self.coefficients[nm] for nm in _COEFF_NAMES]
        qtu = [ph(self.qTu)]
        g_num = [ph(self.beta_G[1]), sp.Integer(0), ph(self.beta_G[0])]
        gh_num = [ph(x) for x in reversed(self.beta_GH)]
        den = [ph(self.alpha_i[2]), sp.Integer(0), ph(self.alpha_i[1]), sp.Integer(0),
               ph(self.alpha_i[0])]
        return coeff + qtu + g_num + gh_num + den

    def parameter_values(self, params) -> list:
        """Values of the parameter symbols for ``params`` (alpha converted to rad)."""
        return [params.I_s, params.I_wo, params.M_s, params.M_w, params.k,
                math.radians(params.alpha_deg), params.s, params.v, params.mu, params.R,
                params.g, params.h, params.t_prime]

    def numeric(self, params) -> dict:
        """Numbers of the model for ``params`` (a :class:`CastorParameters`), through
        functions lambdified from this derivation.

        The run-time route without sympy, :func:`castor_tsypkin.castor.model_numbers.numeric`
        (generated from the same expressions by :func:`numeric_module_source`), returns
        the same dict; the tests compare the two.

        Returns
        -------
        dict
            ``t_prime_m`` [m], ``qTu`` [1/s], ``coefficients`` (``a ... n, d, e``) and
            ``G``/``GH``/``H`` as ``{"num": [...], "den": [...]}`` with coefficients from
            the highest power of ``p`` down and a monic denominator; G's numerator has 3
            entries (degree 2), GH's 4 (degree 3), their denominator 5 (degree 4);
            ``H = GH/G`` has GH's numerator over G's (see :func:`~.model_numbers.pack`).
        """
        from .model_numbers import pack

        if self._compiled is None:
            self._compiled = self.lambdify(self._numeric_exprs())
        vals = [float(x) for x in self._compiled(*self.parameter_values(params))]
        return pack(vals, params)

    # ------------------------------------------------------------------ presentation
    def _ratio(self, betas, powers):
        p = self.p
        num = sum(b * p ** k for b, k in zip(betas, powers))
        a1, a2, a3 = self.alpha_i
        return num, a1 + a2 * p ** 2 + a3 * p ** 4

    def text(self) -> str:
        """Human-readable listing of the coefficients, G(p) and GH(p)."""
        lines = ["Equations of motion (20), gravity lever arm in (20b) corrected:"]
        for eq in self.equations_of_motion:
            lines.append(f"  {sp.sstr(eq.lhs)} = {sp.sstr(eq.rhs)}")
        lines.append("Solved (21)-(22): theta'' = a delta + b theta + c eps', "
                     "delta'' = l delta + m theta + n eps'")
        lines.append("Coefficients (23) and (25):")
        for nm in _COEFF_NAMES:
            lines.append(f"  {nm} = {sp.sstr(sp.factor(self.coefficients[nm]))}")
        lines.append(f"q^T u = {sp.sstr(self.qTu)} = "
                     f"{sp.sstr(sp.factor(sp.simplify(self.physical(self.qTu))))}")
        gn, gd = self._ratio(self.beta_G, (0, 2))
        hn, hd = self._ratio(self.beta_GH, (0, 1, 2, 3))
        lines.append(f"G(p)  = e1^T (pI - A)^-1 u = ({sp.sstr(gn)}) / ({sp.sstr(gd)})")
        lines.append(f"GH(p) = q^T (pI - A)^-1 u  = ({sp.sstr(hn)}) / ({sp.sstr(hd)})")
        lines.append(f"H(p)  = GH(p) / G(p)       = ({sp.sstr(hn)}) / ({sp.sstr(gn)})")
        for i, x in enumerate(self.alpha_i, 1):
            lines.append(f"  alpha_{i} = {sp.sstr(x)}")
        for i, x in enumerate(self.beta_G, 1):
            lines.append(f"  beta_{i} (G) = {sp.sstr(x)}")
        for i, x in enumerate(self.beta_GH, 1):
            lines.append(f"  beta_{i} (GH) = {sp.sstr(x)}")
        return "\n".join(lines)

    def latex(self) -> str:
        """LaTeX (one equation per line) of the coefficients, G(p) and GH(p)."""
        L = sp.latex
        lines = []
        for nm in _COEFF_NAMES:
            lines.append(f"{nm} = {L(sp.factor(self.coefficients[nm]))}")
        lines.append(f"q^T u = {L(self.qTu)} = {L(sp.factor(sp.simplify(self.physical(self.qTu))))}")
        gn, gd = self._ratio(self.beta_G, (0, 2))
        hn, hd = self._ratio(self.beta_GH, (0, 1, 2, 3))
        lines.append(f"G(p) = \\frac{{{L(gn)}}}{{{L(gd)}}}")
        lines.append(f"G(p)H(p) = \\frac{{{L(hn)}}}{{{L(hd)}}}")
        lines.append(f"H(p) = \\frac{{{L(hn)}}}{{{L(gn)}}}")
        for i, x in enumerate(self.alpha_i, 1):
            lines.append(f"\\alpha_{i} = {L(x)}")
        for i, x in enumerate(self.beta_G, 1):
            lines.append(f"\\beta_{i}^{{G}} = {L(x)}")
        for i, x in enumerate(self.beta_GH, 1):
            lines.append(f"\\beta_{i}^{{GH}} = {L(x)}")
        return "\n".join(lines)

    def symbolic_strings(self) -> dict:
        """The symbolic results as strings, for JSON output."""
        return {
            "coefficients": {nm: sp.sstr(self.coefficients[nm]) for nm in _COEFF_NAMES},
            "qTu": sp.sstr(self.qTu),
            "alpha": [sp.sstr(x) for x in self.alpha_i],
            "beta_G": [sp.sstr(x) for x in self.beta_G],
            "beta_GH": [sp.sstr(x) for x in self.beta_GH],
            "G": sp.sstr(self.G),
            "GH": sp.sstr(self.GH),
            "H": sp.sstr(self.H),
        }


_NUMERIC_HEADER = '''# ruff: noqa: E501  (generated expressions, one per line)
"""Numbers of the castor model without sympy: GENERATED, do not edit.

Written by ``python tools/generate_numeric.py`` from the sympy derivation
(:func:`castor_tsypkin.castor.symbolic.numeric_module_source`); a test checks that
this file is what the derivation gives today.  :func:`model_values` is the derivation's
expressions for the coefficients (23)/(25), ``q^T u`` and the numerators and
denominator of G and GH, in the parameters (``alpha`` in rad, ``t_prime`` = t' in m),
unnormalised; :func:`castor_tsypkin.castor.model_numbers.numeric` packs them as
:meth:`~castor_tsypkin.castor.symbolic.CastorDerivation.numeric` does.
"""
from __future__ import annotations

{imports}

__all__ = ["model_values", "COEFFICIENT_NAMES"]

#: names of the coefficients, in the order :func:`model_values` returns them first
COEFFICIENT_NAMES = {coeff_names!r}


'''


def numeric_module_source() -> str:
    """Source text of :mod:`castor_tsypkin.castor._numeric` from this derivation.

    The expressions of :meth:`CastorDerivation._numeric_exprs` printed by sympy's
    Python code printer (as ``lambdify`` prints them), so that the numbers need no
    sympy at run time; ``tools/generate_numeric.py`` writes the file.

    Returns
    -------
    str
        The Python source of the generated module.
    """
    D = derive_model()
    tp = sp.Symbol("t_prime", real=True)
    exprs = [sp.sympify(x).subs(D.symbols["t_prime"], tp) for x in D._numeric_exprs()]
    args = [D.symbols[nm] if nm != "t_prime" else tp for nm in PARAMETER_SYMBOL_NAMES]
    f = sp.lambdify(args, exprs, modules="math")
    import inspect

    body = inspect.getsource(f).replace("_lambdifygenerated", "model_values")
    used = sorted(nm for nm in f.__code__.co_names if hasattr(math, nm))
    imports = f"from math import {', '.join(used)}" if used else ""
    head = _NUMERIC_HEADER.format(imports=imports, coeff_names=_COEFF_NAMES)
    lines = body.rstrip().split("\n")
    sig, ret = lines[0], "\n".join(lines[1:])
    doc = ('    """The derivation\'s expressions (see the module docstring); alpha in rad.\n'
           "\n"
           "    Parameters\n"
           "    ----------\n"
           "    I_s, I_wo, M_s, M_w, k, alpha, s, v, mu, R, g, h, t_prime : float\n"
           "        The castor parameters in SI units, the rake ``alpha`` in rad and the trail\n"
           "        ``t_prime`` in m.\n"
           "\n"
           "    Returns\n"
           "    -------\n"
           "    list of float\n"
           "        The 21 values that :func:`castor_tsypkin.castor.model_numbers.pack` packs: the\n"
           "        coefficients a, b, c, l, m, n, d, e; ``q^T u``; the numerators of G (3) and GH (4);\n"
           "        the common denominator (5).\n"
           '    """\n')
    return head + sig + "\n" + doc + ret.replace(", ", ",\n        ") + "\n"


@functools.lru_cache(maxsize=None)
def derive_model() -> CastorDerivation:
    """The symbolic castor model; derived on the first call, cached afterwards.

    Returns
    -------
    CastorDerivation
        The sympy expressions of the coefficients (23), ``A``, ``u``, ``q``, ``q^T u``,
        ``G(p)``, ``GH(p)`` and ``H(p)``, with the checks of the derivation.
    """
    return CastorDerivation()

