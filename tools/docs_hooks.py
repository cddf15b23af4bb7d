"""MkDocs hook: the reference pages that are generated from the code at build time.

Two pages of the site are not written by hand, so that they cannot drift from the code:

* ``reference/cli.md``, from ffspace's own argument parser (:func:`ffspace.cli.build_parser`):
  every subcommand, its description, usage, and every argument with its value, choices,
  default and help;
* ``reference/problem-file.md``, every problem-file key, from the current single source
  (:func:`problem_file_reference`; today the schema block of the module docstring of
  :mod:`ffspace.space.problem_file`, the defaults and descriptions of the option dataclasses
  of :mod:`ffspace.space.problem` and the valid names of the choice keys).  When the typed
  schema lands, only that function changes.

Both are added as generated files in ``on_files`` (nothing is written into ``docs/``), so
``mkdocs build --strict`` checks their links like any other page.  An inconsistency the
generator can see (a table of the schema block that the loader does not know, or the
reverse) raises, and the build fails.
"""

from __future__ import annotations

import argparse
import dataclasses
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

def _toml(value: Any) -> str:
    """A default as it would be written in TOML (``None``: the key unset)."""
    if value is None:
        return "unset"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def _split_top_level(text: str, sep: str = ";") -> list[str]:
    """``text`` split at ``sep`` outside brackets, braces, parentheses and quotes."""
    parts, depth, quote, current = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(current).strip())
            current = []
            continue
        current.append(ch)
    if "".join(current).strip():
        parts.append("".join(current).strip())
    return parts


def _attributes(cls: type) -> dict[str, str]:
    """The numpy-style ``Attributes`` section of a class docstring, name -> text."""
    doc = inspect.getdoc(cls) or ""
    match = re.search(r"^Attributes\n-+\n(.*?)(?:\n\S[^\n]*\n-+\n|\Z)", doc, re.S | re.M)
    if not match:
        return {}
    out: dict[str, str] = {}
    name = None
    for line in match.group(1).splitlines():
        if line and not line.startswith(" "):
            name = line.strip()
            out[name] = ""
        elif name is not None:
            out[name] += " " + line.strip()
    return {k: v.strip() for k, v in out.items()}


def _schema_block(doc: str) -> tuple[str, dict[str, str], str]:
    """The docstring's prose before the schema, the schema's tables (name -> text), the prose after."""
    lines = doc.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("    ["))
    end = start
    while end < len(lines) and (lines[end].startswith("    ") or not lines[end].strip()):
        end += 1
    tables: dict[str, str] = {}
    name = None
    for line in lines[start:end]:
        match = re.match(r"^    \[(\w+)\]\s*(.*)$", line)
        if match:
            name = match.group(1)
            tables[name] = match.group(2)
        elif name is not None and line.strip():
            tables[name] += " " + line.strip()
    return "\n".join(lines[:start]), tables, "\n".join(lines[end:])


def problem_file_reference() -> str:
    """The problem-file reference page: every table and key, generated from the code.

    The one place that knows where the problem file's keys are described.  Today that is the
    schema block of :mod:`ffspace.space.problem_file`'s module docstring, the fields (defaults)
    and ``Attributes`` docstrings of :class:`ffspace.space.problem.SolverOptions`,
    ``ConstraintOptions`` and ``BaselineOptions``, and the valid names of the choice keys
    (``BACKENDS``, ``NLP_SOLVERS``, ``OBJECTIVE_TERMS``); when the typed schema of the problem
    file exists, this function reads it instead.

    Returns
    -------
    str
        Markdown.

    Raises
    ------
    RuntimeError
        The schema block and the loader disagree on the tables (the build then fails).
    """
    from ffspace.space import problem, problem_file
    from ffspace.space.objectives import OBJECTIVE_TERMS

    intro, tables, outro = _schema_block(inspect.getdoc(problem_file) or "")
    known = set(problem_file._TOP_KEYS)
    if set(tables) != known:
        raise RuntimeError(f"ffspace.space.problem_file: the docstring's schema lists tables {sorted(tables)}, "
                           f"the loader accepts {sorted(known)}")
    options = {"solver": problem.SolverOptions, "constraints": problem.ConstraintOptions,
               "baseline": problem.BaselineOptions}
    choices = {("model", "backend"): problem.BACKENDS, ("solver", "nlp_solver"): problem.NLP_SOLVERS,
               ("model", "base"): ("planar", "spatial")}
    lines = [
        "# Problem-file keys",
        "",
        "This page is generated from ffspace's code each time the site is built (the schema of "
        "`ffspace.space.problem_file`, the defaults of the option classes in `ffspace.space.problem` "
        "and the valid names of each choice). How to write a problem file, with examples: "
        "[Write a problem file](../how-to/problem-file.md).",
        "",
        _rst_to_md(intro.split("\n\n", 1)[1] if "\n\n" in intro else intro).replace("::", ":"),
        "",
    ]
    for table, text in tables.items():
        lines += [f"## `[{table}]`", "", "| key | value | meaning, default |", "|---|---|---|"]
        cls = options.get(table)
        fields = {f.name: f for f in dataclasses.fields(cls)} if cls else {}
        described = _attributes(cls) if cls else {}
        notes = []
        seen = set()
        for entry in _split_top_level(text):
            entry = re.sub(r"^or\s+", "", entry)
            match = re.match(r"^(\w+)\s*(\([^)]*\))?\s*(?:=\s*(.*))?$", entry, re.S)
            if not match:
                notes.append(entry)
                continue
            key = match.group(1)
            value = " ".join(filter(None, (match.group(3), match.group(2)))).strip()
            seen.add(key)
            meaning = []
            if key in described:
                meaning.append(_cell(described[key]))
            if (table, key) in choices:
                meaning.append("one of " + ", ".join(_code(c) for c in choices[(table, key)]))
            if key in fields and fields[key].default is not dataclasses.MISSING:
                meaning.append(f"default {_code(_toml(fields[key].default))}")
            lines.append(f"| `{key}` | {_cell(value)} | {'<br>'.join(meaning)} |")
        for key in fields:
            if key not in seen:
                default = fields[key].default
                shown = f"default {_code(_toml(default))}" if default is not dataclasses.MISSING else ""
                lines.append(f"| `{key}` | | {_cell(described.get(key, ''))}{'<br>' if shown else ''}{shown} |")
        lines.append("")
        lines += [f"{_cell(note)}" for note in notes] + ([""] if notes else [])
        if table == "objective":
            lines += ["Terms of `name` (a single term or a weighted sum such as "
                      "`\"attitude_final + 0.05*effort\"`):", "", "| term | what it minimises |", "|---|---|"]
            lines += [f"| `{term}` | {_cell(meaning)} |" for term, meaning in OBJECTIVE_TERMS.items()]
            lines.append("")
    if outro.strip():
        lines += ["## Notes", "", _rst_to_md(inspect.cleandoc(outro)), ""]
    return "\n".join(lines)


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
