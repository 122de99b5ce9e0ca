"""``.. cli-reference::``: the command-line reference, generated from the argparse parser.

The directive builds :func:`castor_tsypkin.cli.build_parser` and writes, for the main
parser and for every sub-command in the order the parser lists them, a section with
the sub-command's description, its usage line and a table of its options (flags,
metavar, default, help).  So the page cannot drift from the parser: a new option or a
changed help text shows up at the next build.  No dependency beyond Sphinx.
"""
from __future__ import annotations

import argparse

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            return [(name, sub, helps.get(name, "")) for name, sub in action.choices.items()]
    return []


def _flags(action):
    if not action.option_strings:
        return f"``{action.metavar or action.dest}``"
    meta = ""
    if action.nargs != 0:
        m = action.metavar if action.metavar is not None else action.dest.upper()
        meta = " " + (" ".join(m) if isinstance(m, tuple) else str(m))
    return ", ".join(f"``{o}{meta}``" for o in action.option_strings)


def _cell(text):
    text = " ".join(str(text).split())
    return text.replace("|", "\\|") or " "


def _help(action):
    text = action.help or ""
    if text == argparse.SUPPRESS:
        return None
    if "%(" in text:
        params = dict(vars(action), prog="castor-tsypkin")
        params = {k: (v.__name__ if hasattr(v, "__name__") else v) for k, v in params.items()}
        try:
            text = text % params
        except (KeyError, TypeError, ValueError):
            pass
    if action.choices is not None and not isinstance(action, argparse._SubParsersAction):
        text += " Choices: " + ", ".join(f"``{c}``" for c in action.choices) + "."
    return text


def _rst_for(name, parser, summary):
    title = f"castor-tsypkin {name}" if name else "castor-tsypkin"
    lines = [title, "-" * len(title), ""]
    if summary:
        lines += [_cell(summary)[:1].upper() + _cell(summary)[1:] + ".", ""]
    if parser.description:
        lines += [" ".join(parser.description.split()), ""]
    usage = parser.format_usage().strip()
    if usage.startswith("usage: "):
        usage = usage[len("usage: "):]
    lines += [".. code-block:: text", ""] + ["   " + ln for ln in usage.splitlines()] + [""]
    rows = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        text = _help(action)
        if text is None:
            continue
        default = action.default
        show = "" if default in (None, False, argparse.SUPPRESS) or action.nargs == 0 \
            else f"``{default}``"
        rows.append((_flags(action), show, _cell(text)))
    if rows:
        lines += [".. list-table::", "   :header-rows: 1", "   :widths: 30 12 58", "",
                  "   * - option", "     - default", "     - meaning"]
        for flags, default, text in rows:
            lines += [f"   * - {flags}", f"     - {default or ' '}", f"     - {text}"]
        lines.append("")
    return lines


class CliReference(Directive):
    """Insert the generated reference of every ``castor-tsypkin`` command."""

    has_content = False

    def run(self):
        from castor_tsypkin.cli import build_parser

        parser = build_parser()
        lines = [" ".join((parser.description or "").split()), "",
                 ".. code-block:: text", ""]
        lines += ["   " + ln for ln in parser.format_usage().strip().splitlines()] + [""]
        for name, sub, summary in _subparsers(parser):
            lines += _rst_for(name, sub, summary)
        node = nodes.section()
        node.document = self.state.document
        self.state.nested_parse(StringList(lines, source="castor_tsypkin.cli"), self.content_offset,
                                node, match_titles=True)
        return node.children


def setup(app):
    app.add_directive("cli-reference", CliReference)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
