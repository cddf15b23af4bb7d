"""MkDocs hook: the reference pages that are generated from the code at build time.

Two pages of the site are not written by hand, so that they cannot drift from the code:

* ``reference/cli.md``, from ffspace's own argument parser (:func:`ffspace.cli.build_parser`):
  every subcommand, its description, usage, and every argument with its value, choices,
  default and help;
* ``reference/problem-file.md``, every problem-file key, from the problem file's schema
  (:func:`ffspace.space.problem_schema.problem_file_reference`: each key's type, unit,
  default and meaning, from the declarations the reader validates against).

Both are added as generated files in ``on_files`` (nothing is written into ``docs/``), so
``mkdocs build --strict`` checks their links like any other page.  An inconsistency the
generator can see raises, and the build fails.
"""

from __future__ import annotations

import argparse
import inspect
import re
import sys
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[1]
CLI_PAGE = "reference/cli.md"
PROBLEM_FILE_PAGE = "reference/problem-file.md"


# ---------------------------------------------------------------------------- text helpers

def _rst_to_md(text: str) -> str:
    """Docstring markup (reST roles, double backticks) as Markdown inline code."""
    text = re.sub(r":(?:class|func|meth|mod|attr|data|exc|obj):`~?([^`]+)`",
                  lambda m: f"`{m.group(1).split('.')[-1] if m.group(0).count('~') else m.group(1)}`", text)
    return text.replace("``", "`")


def _cell(text: str) -> str:
    """Text that is safe inside a Markdown table cell (code spans kept as they are)."""
    parts = re.split(r"(`[^`]*`)", _rst_to_md(" ".join(str(text).split())))
    out = []
    for part in parts:
        if part.startswith("`") and part.endswith("`") and len(part) > 1:
            out.append(part.replace("|", "\\|"))
        else:
            out.append(part.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
                       .replace("|", "\\|").replace("*", "\\*").replace("_", "\\_"))
    return "".join(out)


def _code(text: str) -> str:
    text = str(text).replace("|", "\\|")
    return f"`` {text} ``" if "`" in text else f"`{text}`"


# ---------------------------------------------------------------------------- command line

def _subparsers(parser: argparse.ArgumentParser) -> argparse._SubParsersAction:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action
    raise RuntimeError("ffspace.cli.build_parser() has no subcommands")


def _argument_row(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    formatter = parser._get_formatter()
    if action.option_strings:
        names = ", ".join(_code(s) for s in action.option_strings)
        value = "" if action.nargs == 0 else formatter._format_args(action, action.dest.upper())
    else:
        names = _code(action.metavar or action.dest)
        value = formatter._format_args(action, action.dest)
        if value == (action.metavar or action.dest):
            value = ""
    extra = []
    if action.choices is not None:
        extra.append("one of " + ", ".join(_code(c) for c in action.choices))
    default = action.default
    if default not in (None, False, [], (), argparse.SUPPRESS) and action.nargs != 0:
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else default
        extra.append(f"default {_code(shown)}")
    if action.required and action.option_strings:
        extra.append("required")
    help_text = formatter._expand_help(action) if action.help else ""
    return (f"| {names} | {_code(value) if value else ''} | {_cell(help_text)}"
            f"{'<br>' if help_text and extra else ''}{'; '.join(extra)} |")


def cli_reference(parser: argparse.ArgumentParser) -> str:
    """The command-line reference page, from the parser itself.

    Parameters
    ----------
    parser
        ``ffspace.cli.build_parser()``.

    Returns
    -------
    str
        Markdown: one section per subcommand, in the order of ``ffspace --help``.
    """
    subparsers = _subparsers(parser)
    summaries = {a.dest: a.help or "" for a in subparsers._choices_actions}
    lines = [
        "# Command line",
        "",
        "This page is generated from ffspace's argument parser (`ffspace.cli.build_parser()`) "
        "each time the site is built: it lists every subcommand and every option the installed "
        "version has. `ffspace COMMAND --help` (or `-h`) prints the same.",
        "",
        "```text",
        parser.format_usage().strip(),
        "```",
        "",
        "| command | what it does |",
        "|---|---|",
    ]
    lines += [f"| [`ffspace {name}`](#ffspace-{name}) | {_cell(summaries.get(name, ''))} |"
              for name in subparsers.choices]
    lines += ["", "Every command exits with status 0 on success, 2 on bad input (one line naming the file, "
              "the element and the problem) and 130 / 143 when interrupted (Ctrl-C / SIGTERM); "
              "`solve` and `reproduce` exit with 1 when a solution is not optimal (the files are still "
              "written). `ffspace --version` prints the version.", ""]
    for name, sub in subparsers.choices.items():
        lines += [f"## `ffspace {name}` {{#ffspace-{name}}}", ""]
        if sub.description:
            lines += [_rst_to_md(inspect.cleandoc(sub.description)), ""]
        lines += ["```text", sub.format_usage().strip(), "```", ""]
        actions = [a for a in sub._actions if not isinstance(a, argparse._HelpAction)]
        if actions:
            lines += ["| argument | value | meaning |", "|---|---|---|"]
            lines += [_argument_row(sub, a) for a in actions]
            lines.append("")
        for group in sub._mutually_exclusive_groups:
            names = ", ".join(_code(a.option_strings[0]) for a in group._group_actions)
            lines += [f"{'Exactly' if group.required else 'At most'} one of {names}.", ""]
        if sub.epilog:
            lines += [_rst_to_md(inspect.cleandoc(sub.epilog)), ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------- problem file

def problem_file_reference() -> str:
    """The problem-file reference page: every table and key, from the schema in code.

    :func:`ffspace.space.problem_schema.problem_file_reference` renders it from
    ``PROBLEM_SCHEMA``, the one place the keys are declared (the reader validates against the
    same schema, and ``ffspace schema problem`` prints it as a JSON Schema); here only the
    site's link to the how-to guide is added below the title.

    Returns
    -------
    str
        Markdown.
    """
    from ffspace.space.problem_schema import problem_file_reference as reference

    title, body = reference().split("\n", 1)
    return (f"{title}\n\nHow to write a problem file, with examples: "
            f"[Write a problem file](../how-to/problem-file.md).\n{body}")


# ---------------------------------------------------------------------------- the hook

def on_files(files: Files, config: Any) -> Files:
    """Add the generated reference pages to the site."""
    if sys.path[:1] != [str(ROOT)]:  # this checkout's ffspace, whatever else is installed
        sys.path.insert(0, str(ROOT))
    from ffspace.cli import build_parser

    for uri, content in ((CLI_PAGE, cli_reference(build_parser())),
                         (PROBLEM_FILE_PAGE, problem_file_reference())):
        existing = files.get_file_from_path(uri)
        if existing is not None:
            raise RuntimeError(f"docs/{uri} is generated at build time: remove the hand-written copy")
        files.append(File.generated(config, uri, content=content))
    return files
