"""Strict JSON everywhere: non-finite numbers are nulls whose reasons the document lists (``null_reasons``).

Every ``--json`` output and every JSON file is parsed with a parser that refuses ``NaN``,
``Infinity`` and ``-Infinity`` (``json.loads(..., parse_constant=refuse)``); the nulls that stand
for non-finite numbers are checked against the values the API returns.
"""

import json
import math

import pytest

from ehss_design import cli
from ehss_design.results import NULL_REASONS, from_json_document, json_document, json_text, jsonable


def _refuse(token):
    raise AssertionError(f"{token} is not strict JSON")


def strict(text: str):
    return json.loads(text, parse_constant=_refuse)


def test_the_strict_parser_does_refuse_the_tokens():
    for text in ('{"a": NaN}', '{"a": Infinity}', '[-Infinity]'):
        with pytest.raises(AssertionError, match="not strict JSON"):
            strict(text)
    assert json.dumps({"a": math.inf}) == '{"a": Infinity}'         # what the writers had to avoid


def test_nonfinite_numbers_become_nulls_with_their_json_pointer_and_reason():
    data = {"margins": {"gain_margin": "inf", "phase_margin": 43.5, "u_max": None},
            "noise": [float("nan"), 1.0, -math.inf], "a/b": {"c~d": math.inf}, "name": "case2"}
    doc = json_document(data)
    assert doc == {"margins": {"gain_margin": None, "phase_margin": 43.5, "u_max": None},
                   "noise": [None, 1.0, None], "a/b": {"c~d": None}, "name": "case2",
                   NULL_REASONS: {"/margins/gain_margin": "inf", "/noise/0": "nan", "/noise/2": "-inf",
                                  "/a~1b/c~0d": "inf"}}
    assert data["noise"][0] != data["noise"][0] and data["margins"]["gain_margin"] == "inf"   # input unchanged
    text = json_text(data, indent=1)
    assert "NaN" not in text and "Infinity" not in text and strict(text) == doc
    back = from_json_document(strict(text))
    assert back == {**jsonable(data), "noise": ["nan", 1.0, "-inf"]}                          # jsonable's form
    assert [float(r) for r in doc[NULL_REASONS].values()][2] == -math.inf                     # float(reason) works


def test_a_document_without_nonfinite_numbers_has_no_reasons_key():
    assert json_document({"a": [1.0, None], "b": "x"}) == {"a": [1.0, None], "b": "x"}
    assert from_json_document({"a": None}) == {"a": None}
    with pytest.raises(TypeError, match="object"):
        json_document([1.0])


def _json_of(capsys, argv):
    status = cli.main([*argv, "--json"])
    out = capsys.readouterr().out
    return status, strict(out)


#: Commands whose --json output holds non-finite numbers (margins of a loop that never crosses, unbounded
#: steady-state errors and white-noise gains), plus cheap ones that hold none.
COMMANDS = {
    "analyze observers": (["analyze", "observers", "--no-simulate", "--no-sweep"], True),
    "analyze closed-loop": (["analyze", "closed-loop", "--controller", "pid", "--sampling", "none"], None),
    "gains": (["gains"], None),
    "check": (["check", "--observer", "cfo", "--gains", "l1=4500,l2=5.0625e6,l3=1.8225e9,filter_gain=360"], None),
    "simulate": (["simulate", "--controller", "pid", "--duration", "0.01"], None),
}


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_json_output_is_strict_json(capsys, name):
    argv, has_nonfinite = COMMANDS[name]
    status, data = _json_of(capsys, argv)
    assert status in (0, 1) and isinstance(data, dict)
    if has_nonfinite:
        assert data[NULL_REASONS]
    for pointer, reason in data.get(NULL_REASONS, {}).items():
        node = data
        for token in pointer[1:].split("/"):
            node = node[int(token)] if isinstance(node, list) else node[token.replace("~1", "/").replace("~0", "~")]
        assert node is None and reason in ("inf", "-inf", "nan"), (pointer, node, reason)


def test_the_nulls_are_the_api_values(capsys):
    """``analyze observers --json``: each listed null is the infinity the API computes there."""
    from ehss_design.analysis.tracking import analyze_observers
    from ehss_design.design import Design

    _, data = _json_of(capsys, COMMANDS["analyze observers"][0])
    result = analyze_observers(Design.paper(), simulate=False, sweep=False)
    api = result.to_dict()
    eso = api["eso"]["steady_state_error"]
    assert [i for i, v in enumerate(eso) if v == "inf"] == [i for i, v in enumerate(data["eso"]["steady_state_error"])
                                                              if v is None] == [2, 3, 4]
    assert from_json_document(data)["eso"]["steady_state_error"] == eso


def test_an_error_as_json_is_strict_json(capsys):
    status = cli.main(["gains", "--bandwidth", "inf", "--json"])
    captured = capsys.readouterr()
    assert status == 2
    data = strict(captured.out)
    assert data["error"]["field"] == "--bandwidth"
