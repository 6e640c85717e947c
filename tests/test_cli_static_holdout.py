"""``handsyn train static`` reports a held-out accuracy besides the training accuracy, on an honest split."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd

from handsyn.cli.main import main
from handsyn.datasets import read_landmark_table
from handsyn.gestures import StaticGestureClassifier

FIX = Path(__file__).parent / "fixtures" / "static"


def _held_out(out: str) -> tuple[float, int]:
    m = re.search(r"held-out accuracy (\d\.\d{3}) on (\d+) rows", out)
    assert m, out
    return float(m.group(1)), int(m.group(2))


def test_time_split_within_each_label(tmp_path, capsys):
    assert main(["train", "static", "--data", str(FIX / "asl_letters_sample.csv"), "--model", "lda",
                 "-o", str(tmp_path / "m.hsm")]) == 0
    out = capsys.readouterr().out
    assert "training accuracy 1.000; held-out accuracy" in out
    assert ("split by time within each label, ordered by frame: first 75 % of each label's rows train, "
            "last 20 % held out after a 5 % gap") in out
    # the same split by hand: each letter's 3 frames, the latest one held out
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    last = df.groupby("label")["frame"].transform("max") == df["frame"]
    clf = StaticGestureClassifier(model="lda").fit_table(df[~last])
    want = float(np.mean(clf.predict_table(df[last])[0] == df.loc[last, "label"].to_numpy()))
    assert _held_out(out) == (round(want, 3), int(last.sum())) and int(last.sum()) == 26


def test_split_by_recording_when_the_table_names_its_sources(tmp_path, capsys):
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    df["source"] = [f"take{i % 3}_{'ab'[i % 2]}.mp4" for i in range(len(df))]  # 6 recordings
    table = tmp_path / "t.csv"
    df.to_csv(table, index=False)
    assert main(["train", "static", "--data", str(table), "--model", "lda", "-o", str(tmp_path / "m.hsm")]) == 0
    out = capsys.readouterr().out
    assert "split by recording: 1 of 6 sources held out" in out
    held = df["source"] == sorted(df["source"].unique())[4]
    clf = StaticGestureClassifier(model="lda").fit_table(df[~held])
    want = float(np.mean(clf.predict_table(df[held])[0] == df.loc[held, "label"].to_numpy()))
    assert _held_out(out) == (round(want, 3), int(held.sum()))


def test_no_holdout_says_so(tmp_path, capsys):
    assert main(["train", "static", "--data", str(FIX / "asl_letters_sample.csv"), "--model", "lda",
                 "--no-holdout", "-o", str(tmp_path / "m.hsm")]) == 0
    assert "training accuracy 1.000; held-out accuracy not computed (--no-holdout)" in capsys.readouterr().out


def test_too_small_a_table_says_why(tmp_path, capsys):
    df = pd.read_csv(FIX / "asl_letters_sample.csv")
    df = df[df["label"].isin(["A", "B"])].groupby("label").head(1)  # one row per label: nothing to hold out
    df.to_csv(tmp_path / "t.csv", index=False)
    assert main(["train", "static", "--data", str(tmp_path / "t.csv"), "--model", "logreg",
                 "-o", str(tmp_path / "m.hsm")]) == 0
    assert "held-out accuracy not computed: too few rows to hold some out" in capsys.readouterr().out
    # the LDA cannot be fitted on as many rows as classes: one error line, no model file
    assert main(["train", "static", "--data", str(tmp_path / "t.csv"), "--model", "lda",
                 "-o", str(tmp_path / "lda.hsm")]) == 2
    assert "cannot train the lda model on 2 rows of 2 classes" in capsys.readouterr().err
    assert not (tmp_path / "lda.hsm").exists()


def test_auto_names_its_choice_and_scores_honestly(tmp_path, capsys):
    """``--model auto`` chooses on the training part only; the held-out line says what it chose there."""
    df = read_landmark_table(FIX / "asl_letters_sample.csv")
    rng = np.random.default_rng(1)
    # 12 frames per letter: the fixture's 3, repeated with small noise in time order (frame 0..11)
    reps = []
    for k in range(4):
        part = df.copy()
        coords = [c for c in df.columns if c[0] in "xyz" and c[1:].isdigit()]
        part[coords] = part[coords].to_numpy() + rng.normal(0, 0.003, (len(df), len(coords)))
        part["frame"] = part["frame"] + 3 * k
        reps.append(part)
    table = tmp_path / "t.csv"
    pd.concat(reps).to_csv(table, index=False)
    assert main(["train", "static", "--data", str(table), "--model", "auto", "-o", str(tmp_path / "m.hsm")]) == 0
    out = capsys.readouterr().out
    m = re.search(r"trained auto \(chose (lda-shrinkage|mlp)\) on 312 rows, 26 classes, 3-D landmarks", out)
    assert m, out
    assert re.search(r"auto chose (lda-shrinkage|mlp) on the training part\)", out), out
    saved = StaticGestureClassifier.load(tmp_path / "m.hsm")
    assert saved.model == "auto" and saved.model_ == m.group(1) and saved.feature_set == "landmarks+angles"
    # the held-out score is the score of auto refitted on the training part alone
    full = pd.read_csv(table)
    # each label's 12 rows: the first 9 (75 %) train, row 10 is the gap, the last 2 are held out
    last = full.groupby("label")["frame"].rank(method="first") > 10
    first = full.groupby("label")["frame"].rank(method="first") <= 9
    part = StaticGestureClassifier(model="auto").fit_table(full[first])
    want = float(np.mean(part.predict_table(full[last])[0] == full.loc[last, "label"].to_numpy()))
    assert _held_out(out) == (round(want, 3), int(last.sum()))
