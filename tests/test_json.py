"""demoskill._json: values ready for json.dumps."""

from __future__ import annotations

import json

import numpy as np

from demoskill._json import jsonable


def test_numpy_values_nested_in_mappings_and_sequences_become_python_values():
    value = {1: (np.float32(0.5), [np.int64(3), np.arange(2)]), "b": {"c": np.bool_(True)}}
    out = jsonable(value)
    assert out == {"1": [0.5, [3, [0, 1]]], "b": {"c": True}}
    assert type(out["1"][1][0]) is int and type(out["b"]["c"]) is bool
    assert json.loads(json.dumps(out)) == out


def test_other_values_are_returned_unchanged():
    marker = object()
    assert jsonable(marker) is marker
    assert jsonable("text") == "text" and jsonable(None) is None
