"""The design-file reference: the committed ``docs/design-file.md`` is the one generated from the schema the
loader uses, it documents every table and key, and the commands it names exist with the options it names
(it once promised a ``report --gate`` that the CLI did not have)."""

import argparse
import re
from pathlib import Path

from ehss_design.cli import build_parser
from ehss_design.design import registry, schema
from ehss_design.presentation.reference import REFERENCE_PATH, design_file_reference

ROOT = Path(__file__).resolve().parents[1]


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def test_the_committed_reference_is_the_generated_one():
    assert registry.names() == ("pid", "eso", "cfo", "ladrc")   # no test controller registered now
    assert (ROOT / REFERENCE_PATH).read_text(encoding="utf-8") == design_file_reference(), (
        "docs/design-file.md is stale: regenerate it with `ehss-design schema -o docs/design-file.md`")


def test_every_table_and_key_of_the_loader_is_documented():
    text = design_file_reference()
    tables = schema()
    assert len(tables) >= 10
    for table in tables:
        assert f"[{table.name}" in text, table.name
        for key in table.keys:
            assert f"`{key.name}`" in text, f"{table.name}.{key.name}"


def test_the_commands_the_reference_names_exist_with_their_options():
    commands = _subparsers(build_parser())
    mentions = re.findall(r"`ehss-design ([a-z-]+)((?: [^`]*)?)`", design_file_reference())
    assert mentions
    for name, rest in mentions:
        assert name in commands, name
        known = {o for action in commands[name]._actions for o in action.option_strings}
        for option in re.findall(r"--[a-z-]+", rest):
            assert option in known, f"ehss-design {name} {option}"
