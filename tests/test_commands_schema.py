"""Tests of ``ffspace schema`` (ffspace.commands.schema) as a user runs it."""

from __future__ import annotations

import json
import tomllib

import jsonschema
import pytest

from ffspace.cli import main
from ffspace.space.problem_schema import problem_file_reference, problem_json_schema
from conftest import REPO_DIR


def test_schema_problem_prints_the_json_schema_that_validates_the_paper_file(capsys, tmp_path):
    assert main(["schema", "problem"]) == 0
    printed = capsys.readouterr().out
    schema = json.loads(printed)
    assert schema == problem_json_schema()
    # what a user does: the schema beside the problem file, named on its first line
    (tmp_path / "problem.schema.json").write_text(printed, encoding="utf-8")
    text = (REPO_DIR / "problems" / "crain_ulrich.toml").read_text(encoding="utf-8")
    assert text.startswith("#:schema ./problem.schema.json\n")
    doc = tomllib.loads(text)
    jsonschema.Draft7Validator(schema).validate(doc)
    doc["solver"]["formulaton"] = "full"
    with pytest.raises(jsonschema.ValidationError, match="formulaton"):
        jsonschema.Draft7Validator(schema).validate(doc)


def test_schema_problem_markdown_prints_the_reference(capsys):
    assert main(["schema", "problem", "--markdown"]) == 0
    assert capsys.readouterr().out == problem_file_reference()


def test_schema_of_an_unknown_kind_is_a_usage_error_listing_the_kinds(capsys):
    with pytest.raises(SystemExit) as info:
        main(["schema", "sweep"])
    assert info.value.code == 2
    assert "invalid choice: 'sweep' (choose from 'problem')" in capsys.readouterr().err
