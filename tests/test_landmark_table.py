"""The landmark table format: lossless round trips, 2-D tables, clear errors."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.datasets import (coord_columns, landmarks_array, landmarks_to_frame, read_any_landmark_table,
                              read_landmark_table, write_landmark_table)
from handsyn.errors import InputError

FIX = Path(__file__).parent / "fixtures" / "static"


def _table(n: int = 7, dims: int = 3, world: bool = True) -> pd.DataFrame:
    rng = np.random.default_rng(0)
    lm = rng.random((n, 21, dims)) * np.array([1, 1, 0.1][:dims])
    w = rng.normal(0, 0.05, (n, 21, 3)) if world else None
    meta = {"source": "cam0", "frame": np.arange(n), "timestamp_ms": np.arange(n) * 33.333333333,
            "hand": 0, "handedness": ["Left", "Right"] * (n // 2) + ["Right"] * (n % 2),
            "handedness_score": rng.random(n), "image_width": 1280, "image_height": 720}
    return landmarks_to_frame(lm, w, meta)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("dims", [2, 3])
def test_round_trip_is_lossless(tmp_path: Path, suffix: str, dims: int) -> None:
    df = _table(dims=dims, world=dims == 3)
    path = write_landmark_table(df, tmp_path / f"t{suffix}")
    back = read_landmark_table(path)
    pd.testing.assert_frame_equal(back, df, check_exact=True)
    assert landmarks_array(back).shape == (7, 21, dims)


def test_three_d_table_gives_two_d_array() -> None:
    df = _table()
    assert np.array_equal(landmarks_array(df, 2), landmarks_array(df)[..., :2])


def test_missing_column_is_named(tmp_path: Path) -> None:
    df = _table().drop(columns=["y7"])
    df.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(InputError, match=r"bad.csv: missing landmark column\(s\) y7"):
        read_landmark_table(tmp_path / "bad.csv")


def test_partial_z_is_rejected(tmp_path: Path) -> None:
    df = _table(world=False).drop(columns=["z3", "z4"])
    df.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(InputError, match="19 of 21 z columns; missing z3, z4"):
        read_landmark_table(tmp_path / "bad.csv")


def test_nan_is_reported_with_row_and_column(tmp_path: Path) -> None:
    df = _table()
    df.loc[4, "x12"] = np.nan
    df.to_csv(tmp_path / "nan.csv", index=False)
    with pytest.raises(InputError, match=r"NaN or infinite value in column x12 at data row 5 "
                                         r"\(line 6 of a CSV, its header line 1\)"):
        read_landmark_table(tmp_path / "nan.csv")


def test_non_numeric_and_unknown_format(tmp_path: Path) -> None:
    df = _table(world=False)
    df["x0"] = df["x0"].astype(object)
    df.loc[2, "x0"] = "oops"
    df.to_csv(tmp_path / "s.csv", index=False)
    with pytest.raises(InputError, match="column x0 is not numeric"):
        read_landmark_table(tmp_path / "s.csv")
    with pytest.raises(InputError, match="unknown table format '.xlsx'"):
        read_landmark_table(tmp_path / "s.xlsx") if (tmp_path / "s.xlsx").write_text("x") else None
    with pytest.raises(InputError, match="file not found"):
        read_landmark_table(tmp_path / "nope.csv")


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    df = _table().drop(columns=["x0"])
    with pytest.raises(InputError):
        write_landmark_table(df, tmp_path / "out.csv")
    assert list(tmp_path.iterdir()) == []


def test_kazuhito_headerless_is_autodetected() -> None:
    df = read_any_landmark_table(FIX / "keypoint_sample.csv")
    assert list(df.columns[-42:]) == coord_columns(2)
    assert set(df["label"]) == {"0", "1", "2"}  # no label file beside the fixture: class ids
    assert np.allclose(landmarks_array(df)[:, 0], 0)  # already wrist-relative


def test_extra_landmarks_are_a_wrong_skeleton(tmp_path: Path) -> None:
    # a 22-joint skeleton (e.g. SHREC / Leap) written with our column names must not pass as a MediaPipe hand
    df = _table(world=False).assign(x21=0.5, y21=0.5, z21=0.0)
    df.to_csv(tmp_path / "22.csv", index=False)
    with pytest.raises(InputError, match=r"22.csv: has landmark column\(s\) x21, y21, z21 beyond the 21 .*"
                                         r"22-point skeleton"):
        read_landmark_table(tmp_path / "22.csv")


def test_partial_world_columns_are_rejected(tmp_path: Path) -> None:
    df = _table().drop(columns=["wz20"])
    df.to_csv(tmp_path / "w.csv", index=False)
    with pytest.raises(InputError, match="has 62 of 63 world landmark columns; missing wz20"):
        read_landmark_table(tmp_path / "w.csv")


def test_headerless_file_of_the_wrong_width_is_named(tmp_path: Path) -> None:
    rows = (FIX / "keypoint_sample.csv").read_text().splitlines()
    (tmp_path / "k41.csv").write_text("\n".join(",".join(r.split(",")[:41]) for r in rows) + "\n")
    with pytest.raises(InputError, match="k41.csv: first line is all numbers .* has 41 columns; expected 43"):
        read_any_landmark_table(tmp_path / "k41.csv")


@pytest.mark.parametrize("edit, message", [
    (lambda f: f[:3] + ["abc"] + f[4:], r"line 6, field 4 \(x1\) is not a finite number: 'abc'"),
    (lambda f: [""] + f[1:], r"line 6, field 1 \(class id\) is not a finite number: empty"),
    (lambda f: ["1.5"] + f[1:], r"line 6: class id '1.5' is not a non-negative integer"),
    (lambda f: f + ["0.5"], r"cannot read Kazuhito keypoint CSV .*Expected 43 fields in line 6, saw 44"),
])
def test_kazuhito_bad_rows_are_named(tmp_path: Path, edit, message: str) -> None:
    rows = (FIX / "keypoint_sample.csv").read_text().splitlines()
    rows[5] = ",".join(edit(rows[5].split(",")))
    (tmp_path / "k.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(InputError, match=message):
        read_any_landmark_table(tmp_path / "k.csv")
