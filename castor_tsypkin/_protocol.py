"""The result protocol shared by every result object: ``to_dict``, ``__str__``, ``_repr_html_``.

Every result (:class:`~castor_tsypkin.relay.locus.LocusResponse`,
:class:`~castor_tsypkin.relay.crossings.LocusCrossing`,
:class:`~castor_tsypkin.relay.cycles.LimitCycle`, ...) follows python-control's
response objects and lmfit's ``ModelResult``:

* ``to_dict()`` returns plain JSON-ready data (``float``, ``int``, ``bool``, ``str``,
  ``None``, lists and dicts; no numpy scalars). A number that is not defined is
  ``None``, and the dict says why (a status, a flag or a ``singular`` mask). The CLI's
  ``--json`` output is built from it.
* ``str()`` is a readable plain-text report, and ``_repr_html_()`` is a small HTML
  table of the same numbers for notebooks.
* ``.plot(ax=None, **kw)`` imports the matching ``*_plot()`` function of
  :mod:`castor_tsypkin.plotting` lazily and returns its
  :class:`~castor_tsypkin.plotting.PlotResult`.

This module imports nothing from the package, so every layer may use it.
"""
from __future__ import annotations

import html
import math

import numpy as np

__all__ = ["json_ready", "html_table", "fmt", "NULL_REASONS"]


#: key of the reasons for the ``null`` numbers of a JSON object (see :func:`json_ready`)
NULL_REASONS = "null_reasons"


def _non_finite_reason(value) -> str:
    if math.isnan(value):
        return "nan: not defined in double precision (0/0 or inf - inf in its computation)"
    return (f"{'+' if value > 0 else '-'}inf: beyond the range of double precision "
            "(an overflow, or a limit that is infinite)")


def _reasons(value, where, out):
    """Collect ``{where: reason}`` for every non-finite float in ``value`` (a number, or a
    list/tuple/array of them, at any depth)."""
    if isinstance(value, (bool, np.bool_)):
        return
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            out[where] = _non_finite_reason(float(value))
    elif isinstance(value, (complex, np.complexfloating)):
        _reasons(value.real, f"{where}.re", out)
        _reasons(value.imag, f"{where}.im", out)
    elif isinstance(value, np.ndarray):
        if value.dtype.kind in "fc" and not np.all(np.isfinite(value)):
            _reasons(value.tolist(), where, out)
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _reasons(v, f"{where}[{i}]", out)


def json_ready(obj):
    """``obj`` with numpy scalars and arrays made plain and non-finite floats made ``None``.

    Dicts keep their key order (keys become ``str``); tuples become lists; complex
    numbers become ``{"re": ..., "im": ...}``.  A dict in which a non-finite number was
    made ``None`` (directly, or inside a list under one of its keys) says why in its own
    key :data:`NULL_REASONS`: ``{"key": reason}`` (``"key[2]"`` for an item of a list),
    so that every ``null`` of the strict JSON carries its reason in the same object.

    Parameters
    ----------
    obj : object
        A value, dict, list, tuple, numpy scalar or array, nested in any way.

    Returns
    -------
    object
        Plain Python data that :func:`json.dumps` writes as strict JSON.

    Examples
    --------
    >>> import numpy as np
    >>> out = json_ready({"f": np.float64(2.5), "bad": float("nan"), "z": 1 + 2j,
    ...                   "a": np.arange(2)})
    >>> {k: v for k, v in out.items() if k != "null_reasons"}
    {'f': 2.5, 'bad': None, 'z': {'re': 1.0, 'im': 2.0}, 'a': [0, 1]}
    >>> out["null_reasons"]["bad"]
    'nan: not defined in double precision (0/0 or inf - inf in its computation)'
    """
    if isinstance(obj, dict):
        out = {str(k): json_ready(v) for k, v in obj.items()}
        why = {}
        for k, v in obj.items():
            if not isinstance(v, dict):
                _reasons(v, str(k), why)
        if why:
            # a reason the object gives itself is more precise than the generic one
            merged = dict(why)
            merged.update(out.get(NULL_REASONS) or {})
            out[NULL_REASONS] = merged
        return out
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (complex, np.complexfloating)):
        return {"re": json_ready(obj.real), "im": json_ready(obj.imag)}
    return obj


def fmt(value, spec=".6g") -> str:
    """Short text of a value for tables: numbers with ``spec``, ``None`` as ``-``.

    Parameters
    ----------
    value : object
        A number, ``None``, a string, a sequence of numbers or anything else.
    spec : str
        Format specification of the numbers.

    Returns
    -------
    str

    Examples
    --------
    >>> fmt(8.747512345), fmt(None), fmt([1.0, 2.5])
    ('8.74751', '-', '[1, 2.5]')
    """
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return format(float(value), spec)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(fmt(v, spec) for v in value) + "]"
    return str(value)


def html_table(title, rows=(), header=None, body=(), notes=()) -> str:
    """A small HTML table (every text escaped).

    Parameters
    ----------
    title : str
        Caption.
    rows : sequence of (str, object)
        Name / value pairs, one table row each (values through :func:`fmt`).
    header, body : sequence of str, sequence of sequences
        A second table with column ``header`` and one row per item of ``body``.
    notes : sequence of str
        Lines under the tables.

    Returns
    -------
    str
        The HTML text (a ``<div>`` with the tables), for ``_repr_html_``.
    """
    esc = html.escape
    out = [f"<div><strong>{esc(str(title))}</strong>"]
    if rows:
        out.append("<table>")
        out.extend(f"<tr><th style=\"text-align:left\">{esc(str(k))}</th>"
                   f"<td style=\"text-align:left\">{esc(fmt(v))}</td></tr>" for k, v in rows)
        out.append("</table>")
    if header is not None:
        out.append("<table><tr>" + "".join(f"<th>{esc(str(h))}</th>" for h in header)
                   + "</tr>")
        out.extend("<tr>" + "".join(f"<td>{esc(fmt(c))}</td>" for c in r) + "</tr>"
                   for r in body)
        out.append("</table>")
    out.extend(f"<p>{esc(str(n))}</p>" for n in notes)
    out.append("</div>")
    return "\n".join(out)
