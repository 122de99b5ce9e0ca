"""The CLI contract of issue 30, as helpers for the tests that check it.

* :func:`strict_json` parses JSON as a strict parser does: ``NaN``, ``Infinity`` and
  ``-Infinity`` (which Python's ``json.loads`` accepts by default) are errors, and every
  ``null_reasons`` entry names a key of its object whose value is ``null``;
* :func:`assert_answer` checks "a result, a cost line or a one-line error": status 0 with
  stdout (strict JSON when asked) and nothing on stderr but notices, or status 2 with
  exactly one line on stderr, the ``castor-tsypkin: error:`` prefix and no traceback.
"""
from __future__ import annotations

import json

PREFIX = "castor-tsypkin: error: "

__all__ = ["strict_json", "assert_answer", "assert_one_line_error", "PREFIX", "walk"]


def _reject(token):
    raise ValueError(f"not strict JSON: {token}")


def walk(obj):
    """Every dict inside ``obj`` (itself included)."""
    if isinstance(obj, dict):
        yield obj
        for v in obj.values():
            yield from walk(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from walk(v)


def _base(key):
    return key.split("[", 1)[0].split(".", 1)[0]


def strict_json(text):
    """``json.loads`` that refuses NaN/Infinity and checks every reason of a null."""
    data = json.loads(text, parse_constant=_reject)
    for d in walk(data):
        for key in d.get("null_reasons", {}) or {}:
            assert _base(key) in d, (key, sorted(d))
    return data


#: progress lines of the long commands (not messages: they come before the result)
NOTICES = ("sweep: ", "paper: ")


def assert_one_line_error(status, out, err, *fragments):
    """Status 2, one line on stderr with the prefix and no traceback (besides the
    progress lines of sweep and paper); returns the message after the prefix."""
    assert "Traceback" not in err and "Traceback" not in out, err
    lines = [ln for ln in err.splitlines() if not ln.startswith(NOTICES)]
    assert status == 2, (status, err, out[:300])
    assert len(lines) == 1 and lines[0].startswith(PREFIX), err
    msg = lines[0][len(PREFIX):]
    for f in fragments:
        assert f in msg, (f, msg)
    return msg


def assert_answer(status, out, err, json_out=False, notices=NOTICES):
    """A result (status 0; strict JSON when ``json_out``; stderr holds only progress
    notices) or a one-line error (status 2).  Returns the parsed JSON, the error
    message, or the text."""
    assert "Traceback" not in err and "Traceback" not in out, err
    assert status in (0, 2), (status, err)
    if status == 2:
        return assert_one_line_error(status, out, err)
    bad = [ln for ln in err.splitlines() if not ln.startswith(notices)]
    assert bad == [], err
    if json_out:
        return strict_json(out)
    return out
