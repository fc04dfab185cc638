"""The design-file reference, written from the one schema the loader uses (so the two cannot drift)."""

import math

from ehss_design.design import registry, schema

__all__ = ["design_file_reference", "REFERENCE_PATH"]

#: Where the repository keeps the generated reference (a test checks it is current).
REFERENCE_PATH = "docs/design-file.md"


def _value(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _cell(text) -> str:
    """Text for a Markdown table cell: a ``|`` (as in ``|x1 - x_d|``) would end the cell."""
    return str(text).replace("|", "\\|")


def _range(key) -> str:
    if key.choices:
        return " / ".join(f"`{c}`" for c in key.choices)
    if key.low is None and key.high is None:
        return ""
    low = "" if key.low is None else f"{_value(key.low)} {'<=' if key.low_inclusive else '<'} "
    high = "" if key.high is None else f" <= {_value(key.high)}"
    return f"{low}x{high}"


def _default(key) -> str:
    if key.default is None:
        return key.default_doc or "none"
    from ehss_design.model.schema import REQUIRED

    if key.default is REQUIRED:
        return "required"
    return f"`{_value(key.default)}`"


def design_file_reference() -> str:
    """Markdown describing every table and key of a design file: type, unit, default, range, meaning."""
    lines = [
        "# The design file",
        "",
        "A design file is TOML (UTF-8). Every table and key is optional; a missing key takes its default.",
        "Unknown tables and keys, values of the wrong type and values out of range are refused with one",
        "line naming the table, the key and the value. Units are SI. This page is generated from the",
        "schema the loader uses (`ehss-design schema`), so it lists exactly what the loader accepts.",
        "",
        "Complete, commented examples: [`examples/paper.toml`](../examples/paper.toml) (the paper's",
        "design) and [`examples/press.toml`](../examples/press.toml) (a 500 kg press).",
        "",
        "| table | read by | what it holds |",
        "| --- | --- | --- |",
    ]
    tables = schema()
    for table in tables:
        name = f"[{table.name}.NAME]" if table.named else f"[{table.name}]"
        lines.append(f"| `{name}` | {table.owner} | {_cell(table.doc)} |")
    controllers = registry.controllers()
    lines += ["", "Registered controllers and the tables they read:", ""]
    lines += [f"* `{c.name}` ({c.label}): {c.description}; tables "
              + ", ".join(f"`[{t}]`" for t in c.table_names()) for c in controllers]
    for table in tables:
        name = f"[{table.name}.NAME]" if table.named else f"[{table.name}]"
        lines += ["", f"## `{name}`", "", table.doc, "",
                  "| key | type | unit | default | range | meaning |", "| --- | --- | --- | --- | --- | --- |"]
        for key in table.keys:
            lines.append(f"| `{key.name}` | {key.kind} | {key.unit or ''} | {_cell(_default(key))} | "
                         f"{_range(key)} | {_cell(key.doc)} |")
        if table.open_keys is not None:
            lines.append(f"| *any of* {', '.join(f'`{n}`' for n in table.open_names)} | {table.open_keys.kind} | "
                         f"| | | {_cell(table.open_keys.doc)} |")
    return "\n".join(lines) + "\n"
