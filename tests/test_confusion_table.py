"""The one confusion table of static and dynamic gestures: counts (or row %), garbage row/column, unknown labels."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import confusion_matrix

from handsyn.errors import InputError
from handsyn.gestures.dynamic import GARBAGE
from handsyn.evaluation import confusion_table
from handsyn.gestures.evaluation import CONFUSION_DPI, confusion_figure, plot_confusion
from handsyn.viz.figures import pyplot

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


def _cells_drawn(fig) -> dict[tuple[int, int], str]:
    """The number written in each cell of the heat map: (row, column) -> text."""
    ax = fig.axes[0]
    cells = {}
    for t in ax.texts:
        x, y = t.get_position()
        cells[(int(round(y)), int(round(x)))] = t.get_text()
    return cells


def test_the_plot_writes_each_cells_value_and_labels_rows_and_columns():
    t = confusion_table(TRUE, PRED, labels=["a", "b", "c"])        # counts: a 2/1/0, b 0/2/1, c 1/0/1
    fig = confusion_figure(t, title="counts")
    try:
        ax = fig.axes[0]
        assert [x.get_text() for x in ax.get_xticklabels()] == ["a", "b", "c"]
        assert [y.get_text() for y in ax.get_yticklabels()] == ["a", "b", "c"]
        assert ax.get_xlabel() == "predicted" and ax.get_ylabel() == "true" and ax.get_title() == "counts"
        # every non-zero cell is written with its count, at its row and column; zero cells stay blank
        assert _cells_drawn(fig) == {(0, 0): "2", (0, 1): "1", (1, 1): "2", (1, 2): "1", (2, 0): "1", (2, 2): "1"}
        np.testing.assert_allclose(ax.images[0].get_array(), t.to_numpy() / t.to_numpy().sum(axis=1, keepdims=True))
    finally:
        pyplot().close(fig)
    pct = confusion_figure(confusion_table(TRUE, PRED, labels=["a", "b", "c"], normalize=True))
    cells = _cells_drawn(pct)
    pyplot().close(pct)
    assert cells == {(0, 0): "67", (0, 1): "33", (1, 1): "67", (1, 2): "33", (2, 0): "50", (2, 2): "50"}


def test_the_png_shows_each_cells_row_fraction_as_its_colour_also_for_a_non_square_table(tmp_path):
    """Read the written PNG back: at each cell (beside its number) the colour is the Blues colour of that cell's
    fraction of its row; the unknown prediction ``z`` has its own column."""
    import matplotlib
    from PIL import Image

    t = confusion_table(["a", "a", "b", "b", "b", "b"], ["a", "z", "b", "b", "b", "a"])
    assert list(t.columns) == ["a", "b", "z"] and t.loc["a", "z"] == 1
    png = plot_confusion(t, tmp_path / "cm.png", title="with an unknown prediction")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255
    fig = confusion_figure(t, title="with an unknown prediction")   # the same layout, to find the cells
    try:
        fig.set_dpi(CONFUSION_DPI)
        fig.canvas.draw()                       # as saving does: places the (equal-aspect) axes
        w, h = fig.canvas.get_width_height()
        assert img.shape[:2] == (h, w)
        assert _cells_drawn(fig) == {(0, 0): "1", (0, 2): "1", (1, 0): "1", (1, 1): "3"}
        frac = t.to_numpy() / t.to_numpy().sum(axis=1, keepdims=True)
        blues = matplotlib.colormaps["Blues"]
        for i in range(2):
            for j in range(3):
                x, y = fig.axes[0].transData.transform((j + 0.3, i + 0.3))   # inside the cell, off its number
                got = img[int(round(h - y)), int(round(x))]
                np.testing.assert_allclose(got, blues(frac[i, j])[:3], atol=3 / 255, err_msg=f"cell {i}, {j}")
    finally:
        pyplot().close(fig)
