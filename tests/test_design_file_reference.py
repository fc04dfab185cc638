"""The design-file reference (docs/design-file.md) is generated from the schema the loader uses, and is current."""

from pathlib import Path

from ehss_design.design import schema
from ehss_design.presentation.reference import REFERENCE_PATH, design_file_reference

ROOT = Path(__file__).resolve().parents[1]


def test_committed_reference_is_the_generated_one():
    committed = (ROOT / REFERENCE_PATH).read_text(encoding="utf-8")
    assert committed == design_file_reference(), (
        "docs/design-file.md is stale: regenerate it with `ehss-design schema -o docs/design-file.md`")


def test_every_table_and_key_of_the_loader_is_documented():
    text = design_file_reference()
    tables = schema()
    assert len(tables) >= 10
    for table in tables:
        assert f"[{table.name}" in text, table.name
        for key in table.keys:
            assert f"`{key.name}`" in text, f"{table.name}.{key.name}"
