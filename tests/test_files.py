"""files.py: finite-only JSON and the JsonDocument base of results at the edge."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest

from acm_design.errors import InputError
from acm_design.files import JsonDocument, dumps


@dataclass(frozen=True)
class Sweep(JsonDocument):
    name: str
    values: list
    rows: list


def test_a_document_holds_its_json_form_and_reads_back_equal():
    r = Sweep("gamma", np.array([0.0, 50.0]), [{"max_pe": np.float64(1.5), "pe_1": math.nan}])
    assert r.values == [0.0, 50.0] and type(r.values[0]) is float  # numpy -> plain
    assert r.rows == [{"max_pe": 1.5, "pe_1": None}]  # NaN -> null, never NaN in a file
    text = dumps(r.to_json())
    assert list(json.loads(text)) == ["name", "values", "rows"]  # the fields' order
    assert Sweep.from_json(json.loads(text)) == r


@pytest.mark.parametrize(
    "data,message",
    [
        ([1, 2], r"sweep.json: expected a JSON object, not list"),
        ({"name": "x", "values": []}, r"not a Sweep document \(missing key\(s\) rows\)"),
        (
            {"name": "x", "values": [], "rows": [], "more": 1},
            r"not a Sweep document \(unknown key\(s\) more\)",
        ),
    ],
)
def test_a_wrong_document_is_refused_in_one_line(data, message):
    with pytest.raises(InputError, match=message):
        Sweep.from_json(data, "sweep.json")


def test_a_document_is_a_copy_and_a_defaulted_field_may_be_absent():
    @dataclass(frozen=True)
    class Timed(JsonDocument):
        rows: list
        seconds: float | None = None

    r = Timed([{"max_pe": 1.0}], 2.5)
    r.to_json()["rows"][0]["max_pe"] = -1.0  # changing the document leaves the result
    assert r.rows == [{"max_pe": 1.0}]
    assert Timed.from_json({"rows": []}) == Timed([])  # e.g. a --json without its wall time
