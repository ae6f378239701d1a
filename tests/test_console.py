"""Reports as strict JSON: what any JSON reader accepts, on stdout and in report files alike."""

from __future__ import annotations

import json

import numpy as np

from caver_cli.console import json_document


def test_non_finite_numbers_become_null_and_numpy_values_numbers():
    text = json_document({"floor": float("nan"), "auc": np.float32(1.5), "curve": np.array([1.0, np.inf]),
                          "runs": (np.int64(3),)})
    assert json.loads(text, parse_constant=lambda name: (_ for _ in ()).throw(ValueError(name))) == {
        "floor": None, "auc": 1.5, "curve": [1.0, None], "runs": [3]}
