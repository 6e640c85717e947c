"""The one confusion table of static and dynamic gestures: counts (or row %), garbage row/column, unknown labels."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import confusion_matrix

from handsyn.errors import InputError
from handsyn.gestures.dynamic import GARBAGE
from handsyn.gestures.evaluation import confusion_table, plot_confusion

TRUE = ["a", "a", "b", "b", "b", "c", "c", "a"]
PRED = ["a", "b", "b", "b", "c", "c", "a", "a"]


def test_counts_match_sklearn():
    t = confusion_table(TRUE, PRED)
    assert list(t.index) == list(t.columns) == ["a", "b", "c"]
    assert t.index.name == "true" and t.columns.name == "predicted"
    np.testing.assert_array_equal(t.to_numpy(), confusion_matrix(TRUE, PRED, labels=["a", "b", "c"]))
    assert t.to_numpy().dtype.kind == "i"


def test_row_percentages_and_label_order():
    t = confusion_table(TRUE, PRED, labels=["c", "b", "a"], normalize=True)
    assert list(t.index) == ["c", "b", "a"]
    np.testing.assert_allclose(t.sum(axis=1), 100.0)
    assert t.loc["b", "b"] == pytest.approx(200 / 3) and t.loc["a", "b"] == pytest.approx(100 / 3)


def test_unknown_predictions_become_extra_columns_so_nothing_is_dropped():
    # a recogniser may name a gesture outside the evaluated set (e.g. a rule letter that is not in the data)
    t = confusion_table(["a", "a", "b"], ["a", "z", "y"], labels=["a", "b"])
    assert list(t.index) == ["a", "b"] and list(t.columns) == ["a", "b", "y", "z"]
    assert t.loc["a", "z"] == 1 and t.loc["b", "y"] == 1 and t.to_numpy().sum() == 3


def test_garbage_row_and_column_even_when_absent():
    t = confusion_table(["a", "b", GARBAGE], ["a", GARBAGE, GARBAGE], garbage=GARBAGE)
    assert list(t.index) == list(t.columns) == ["a", "b", GARBAGE]
    assert t.loc["b", GARBAGE] == 1 and t.loc[GARBAGE, GARBAGE] == 1
    empty = confusion_table(["a"], ["a"], garbage=GARBAGE, normalize=True)
    assert empty.loc[GARBAGE].tolist() == [0.0, 0.0]     # an empty row stays 0, not NaN


def test_bad_input_is_named():
    with pytest.raises(InputError, match="true label\\(s\\) c are not among the labels a, b"):
        confusion_table(["a", "c"], ["a", "a"], labels=["a", "b"])
    with pytest.raises(InputError, match="3 true labels but 2 predictions"):
        confusion_table(["a", "b", "c"], ["a", "b"])


def test_plot_of_a_non_square_table(tmp_path):
    t = confusion_table(["a", "a", "b"], ["a", "z", "b"])
    png = plot_confusion(t, tmp_path / "cm.png", title="with an unknown prediction")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
