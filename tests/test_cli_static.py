"""``handsyn train static``, ``predict`` and ``recognize`` on files, including bad input."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.cli.main import main

FIX = Path(__file__).parent / "fixtures" / "static"


def test_train_then_predict_keeps_row_order(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = tmp_path / "m.hsm"
    assert main(["train", "static", "--data", str(FIX / "asl_letters_sample.csv"), "--model", "lda",
                 "-o", str(model)]) == 0
    src = pd.read_csv(FIX / "asl_letters_sample.csv").sample(frac=1, random_state=1)
    shuffled = tmp_path / "shuffled.csv"
    src.to_csv(shuffled, index=False)
    out = tmp_path / "out.csv"
    assert main(["predict", str(model), str(shuffled), "-o", str(out)]) == 0
    res = pd.read_csv(out)
    assert list(res["frame"]) == list(src["frame"]) and list(res["label"]) == list(src["label"])
    assert {"predicted", "score"} <= set(res.columns)
    assert (res["predicted"] == res["label"]).mean() > 0.9


def test_train_on_kazuhito_headerless(tmp_path: Path) -> None:
    model = tmp_path / "k.hsm"
    assert main(["train", "static", "--data", str(FIX / "keypoint_sample.csv"), "-o", str(model)]) == 0
    out = tmp_path / "o.parquet"
    assert main(["predict", str(model), str(FIX / "keypoint_sample.csv"), "-o", str(out)]) == 0
    assert len(pd.read_parquet(out)) == 46


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "handsyn", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.mark.parametrize("mutate, message", [
    (lambda df: df.drop(columns=["x5"]), "missing landmark column(s) x5"),
    (lambda df: df.drop(columns=["z1", "z2", "z3"]), "has 18 of 21 z columns"),
    (lambda df: df.assign(y9=np.where(np.arange(len(df)) == 2, np.nan, df["y9"])),
     "NaN or infinite value in column y9 at data row 3 (line 4 of a CSV, its header line 1)"),
    (lambda df: df.assign(x21=0.1, y21=0.2, z21=0.0), "has landmark column(s) x21, y21, z21 beyond the 21"),
])
def test_bad_tables_give_one_clear_line(tmp_path: Path, mutate, message: str) -> None:
    bad = tmp_path / "bad.csv"
    mutate(pd.read_csv(FIX / "asl_letters_sample.csv")).to_csv(bad, index=False)
    r = _run("train", "static", "--data", str(bad), "-o", str(tmp_path / "m.hsm"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("handsyn: error: ") and message in lines[0], r.stderr
    assert not (tmp_path / "m.hsm").exists()


def test_missing_file_and_corrupt_model(tmp_path: Path) -> None:
    r = _run("train", "static", "--data", str(tmp_path / "nope.csv"), "-o", str(tmp_path / "m.hsm"))
    assert r.returncode == 2 and "nope.csv: file not found" in r.stderr
    (tmp_path / "m.hsm").write_text("garbage")
    r = _run("predict", str(tmp_path / "m.hsm"), str(FIX / "asl_letters_sample.csv"), "-o", str(tmp_path / "o.csv"))
    assert r.returncode == 2 and "not a handsyn model file" in r.stderr
    assert not (tmp_path / "o.csv").exists()


def test_recognize_landmark_table_with_rules(tmp_path: Path) -> None:
    out = tmp_path / "g.csv"
    assert main(["recognize", str(FIX / "asl_letters_sample.csv"), "-o", str(out)]) == 0
    res = pd.read_csv(out)
    assert len(res) == 78 and {"gesture", "score", "thumb", "pinky"} <= set(res.columns)


def test_recognize_output_format_is_checked_first_and_parquet_works(tmp_path: Path, capsys) -> None:
    assert main(["recognize", str(FIX / "asl_letters_sample.csv"), "-o", str(tmp_path / "g.xlsx")]) == 2
    assert "g.xlsx: output must end in .csv or .parquet" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    assert main(["recognize", str(FIX / "asl_letters_sample.csv"), "-o", str(tmp_path / "g.parquet")]) == 0
    assert len(pd.read_parquet(tmp_path / "g.parquet")) == 78
