"""The top-level command line (ffspace.cli): help texts a terminal shows."""

import re

import pytest

from ffspace.cli import build_parser


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return parser, action.choices


def test_every_help_text_shows_plain_quotes_not_the_docstrings_markup():
    parser, commands = _subparsers()
    assert len(commands) >= 10
    for name, sub in [("ffspace", parser), *commands.items()]:
        text = sub.format_help()
        assert "``" not in text, name
        assert not re.search(r":(func|mod|class|meth|attr|data):`", text), name
    # the markup became single quotes: what was code stays marked as code
    assert "`ffspace solve PROBLEM.toml --out DIR`" in commands["solve"].format_help()


def test_the_help_exits_zero_and_prints_it(capsys):
    from ffspace.cli import main

    with pytest.raises(SystemExit) as done:
        main(["solve", "--help"])
    assert done.value.code == 0
    assert "``" not in capsys.readouterr().out
