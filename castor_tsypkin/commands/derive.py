"""``castor-tsypkin derive``: the symbolic model and, for a case or file, its numbers.

Without ``--case``/``--params`` it prints the symbolic coefficients (23), ``q^T u`` and
``G(p)``, ``G(p)H(p)`` with the alpha_i, beta_i of (38)-(39).  With one, it adds the
numbers; ``--json`` prints::

    {"case": N|null, "t_prime_m": float, "qTu": float,
     "coefficients": {"a", "b", "c", "l", "m", "n", "d", "e"},
     "G": {"num": [...], "den": [...]}, "GH": {"num": [...], "den": [...]},
     "H": {"num": [...], "den": [...]} or null}

(plus ``name``, ``parameters`` and ``symbolic``), with polynomial coefficients from the
highest power of ``p`` down and monic denominators, as python-control writes them.
``H = GH/G`` (Fig. 8's feedback block) is GH's numerator over G's; it is null only when
G's numerator vanishes identically.
"""
from __future__ import annotations

from .common import add_system_arguments, print_json

__all__ = ["register", "run", "derive_report"]


def register(subparsers):
    """Add the ``derive`` parser to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``derive`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin derive``.
    """
    p = subparsers.add_parser(
        "derive", help="symbolic model (23), G(p), H(p), G(p)H(p); numbers for a case or file",
        description="Print the castor model derived with sympy from the equations of motion "
                    "(20): the coefficients a, b, c, l, m, n, d, e of (23)/(25), q^T u, and "
                    "G(p) = e1^T (pI-A)^-1 u, G(p)H(p) = q^T (pI-A)^-1 u.  With --case or "
                    "--params, also their numbers.")
    add_system_arguments(p, tf=False, required=False)
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--latex", action="store_true", help="print the symbolic results as LaTeX")
    fmt.add_argument("--json", action="store_true", help="print JSON (numbers if a case or "
                                                         "file is given)")
    p.set_defaults(func=run)
    return p


def derive_report(params, case=None) -> dict:
    """The JSON-ready numeric report of ``derive`` for ``params``.

    Parameters
    ----------
    params : CastorParameters
    case : int, optional
        The paper case number, if any (copied into the report).

    Returns
    -------
    dict
        The coefficients, ``A``, ``u``, ``q``, ``q^T u``, ``G``, ``GH`` and ``H`` as
        numbers, ready for :func:`~castor_tsypkin.commands.common.print_json`.
    """
    from ..castor import derive_model

    num = derive_model().numeric(params)
    return {
        "case": case,
        "name": params.name,
        "t_prime_m": num["t_prime_m"],
        "qTu": num["qTu"],
        "coefficients": num["coefficients"],
        "G": num["G"],
        "GH": num["GH"],
        "H": num["H"],
        "parameters": params.to_dict(),
    }


def _poly(coeffs):
    deg = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        k = deg - i
        if c == 0:
            continue
        mono = "" if k == 0 else "p" if k == 1 else f"p^{k}"
        coef = "" if (c == 1 and k) else "-" if (c == -1 and k) else f"{c:.10g} "
        terms.append((coef + mono).strip())
    return " + ".join(terms).replace("+ -", "- ") or "0"


def run(args):
    """Run ``castor-tsypkin derive``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin derive``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..castor import CastorParameters, derive_model, paper_case

    D = derive_model()
    params = case = None
    if args.case is not None:
        params, case = paper_case(args.case), int(args.case)
    elif args.params is not None:
        params = CastorParameters.from_toml(args.params)

    if args.json:
        out = derive_report(params, case) if params is not None else {"case": None}
        out["symbolic"] = D.symbolic_strings()
        print_json(out)
        return 0
    print(D.latex() if args.latex else D.text())
    if params is None:
        return 0
    rep = derive_report(params, case)
    print()
    print(f"Numbers for {params.name or args.params}:")
    print(f"  t' = {rep['t_prime_m']:.10g} m")
    units = {"a": "rad/(m s^2)", "b": "1/s^2", "c": "rad/s^2", "l": "1/s^2", "m": "m/(rad s^2)",
             "n": "m/s^2", "d": "s", "e": "s/m"}
    for nm, val in rep["coefficients"].items():
        print(f"  {nm} = {val:.10g} [{units[nm]}]")
    print(f"  q^T u = {rep['qTu']:.10g} [1/s]")
    for key in ("G", "GH", "H"):
        if rep[key] is not None:
            print(f"  {key}(p) = ({_poly(rep[key]['num'])}) / ({_poly(rep[key]['den'])})")
    return 0
