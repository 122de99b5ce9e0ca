"""``castor-tsypkin cases``: the paper's parameter table (Fig. 7) with t' and initial conditions.

``--json`` prints the same as a list of objects; ``--case N --toml`` prints one case as a
parameter file that ``--params`` reads back.
"""
from __future__ import annotations

from .common import print_json

__all__ = ["register", "run", "cases_table"]

_COLS = (("I_s", "I_s", "{:.3f}"), ("I_wo", "I_wo", "{:.3f}"), ("M_s", "M_s", "{:g}"),
         ("M_w", "M_w", "{:g}"), ("k", "k", "{:.0e}"), ("alpha_deg", "alpha", "{:g}"),
         ("s", "s", "{:.5f}"), ("v", "v", "{:g}"), ("mu", "mu", "{:g}"), ("R", "R", "{:g}"),
         ("g", "g", "{:g}"), ("h", "h", "{:g}"))
_UNITS = ("kg m2", "kg m2", "kg", "kg", "N/m", "deg", "m", "m/s", "-", "N", "m/s2", "m")


def register(subparsers):
    """Add the ``cases`` parser to ``subparsers``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command parsers of :func:`castor_tsypkin.cli.build_parser`; the
        ``cases`` parser is added to them.

    Returns
    -------
    argparse.ArgumentParser
        The parser of ``castor-tsypkin cases``.
    """
    p = subparsers.add_parser(
        "cases", help="the paper's cases (Fig. 7) with t' and initial conditions",
        description="Print the 25 cases of Fig. 7 (22-25 repeat 11, 5, 12, 13 from an "
                    "infinitesimal start) with the derived trail t' = (r_w+r_t) sin(alpha) - s "
                    "and the initial state (theta, theta', delta, delta').")
    p.add_argument("--case", type=int, metavar="N", help="only case N (1-25)")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print JSON")
    fmt.add_argument("--toml", action="store_true",
                     help="print the case as a TOML parameter file (needs --case)")
    p.set_defaults(func=run)
    return p


def cases_table(numbers=None) -> list:
    """One dict per case: ``case``, ``repeats``, the parameters, ``t_prime_m``, ``x0``.

    Parameters
    ----------
    numbers : iterable of int, optional
        The cases (default all, 1-25).

    Returns
    -------
    list of dict
    """
    from ..castor import initial_condition, paper_case
    from ..castor.cases import REPEATS

    rows = []
    for n in numbers or range(1, 26):
        params = paper_case(n)
        row = {"case": n, "repeats": REPEATS.get(n)}
        row.update({k: v for k, v in params.to_dict().items() if k != "name"})
        row["t_prime_m"] = params.t_prime
        row["x0"] = initial_condition(n).tolist()
        rows.append(row)
    return rows


def run(args):
    """Run ``castor-tsypkin cases``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line of ``castor-tsypkin cases``.

    Returns
    -------
    int
        The exit status: 0 on success.

    Raises
    ------
    ValueError
        For bad input, which the CLI prints as one line with exit status 2.
    """
    from ..castor import paper_case

    numbers = None
    if args.case is not None:
        paper_case(args.case)  # raises "no paper case N; cases are 1–25"
        numbers = [args.case]
    if args.toml:
        if args.case is None:
            raise ValueError("--toml needs --case N")
        print(paper_case(args.case).to_toml(), end="")
        return 0
    rows = cases_table(numbers)
    if args.json:
        print_json(rows)
        return 0
    head = ["case"] + [c[1] for c in _COLS] + ["t'", "x0 = (theta, theta', delta, delta')"]
    units = [""] + list(_UNITS) + ["m", "rad, rad/s, m, m/s"]
    body = []
    for r in rows:
        cells = [f"{r['case']}"] + [fmt.format(r[key]) for key, _, fmt in _COLS]
        cells.append(f"{r['t_prime_m']:.5f}")
        cells.append("(" + ", ".join(f"{x:g}" for x in r["x0"]) + ")")
        if r["repeats"]:
            cells[-1] += f"  [as {r['repeats']}, small start]"
        body.append(cells)
    widths = [max(len(x[i]) for x in [head, units] + body) for i in range(len(head) - 1)]

    def line(cells):
        return "  ".join(c.rjust(w) for c, w in zip(cells, widths)) + "  " + cells[-1]

    print("Fig. 7 - parameters of the paper's cases (r_w + r_t = 0.3 m)")
    print(line(head))
    print(line(units))
    for cells in body:
        print(line(cells))
    return 0
