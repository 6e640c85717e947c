"""Issue 18, EMG / PLS / body slice: every bad input ends in one clear error (or a loud warning with its numbers),
never a traceback, a silent wrong answer or a half-written output. Real EMG slices, real landmark pairs and real
MSRAction3D skeletons from tests/fixtures."""
from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import one_error_line
from numpy.lib import format as npy

from handsyn.cli.main import main
from handsyn.body.skeletons import read_skeleton_npz
from handsyn.emg import linear_envelope
from handsyn.emg.readers import read_3dc_file
from handsyn.errors import InputError, ModelFileError
from handsyn.persist import load_model, save_model
from handsyn.pls.law import LAW_KIND, PLSControlLaw

FIX = Path(__file__).parent / "fixtures"
EMG = FIX / "emg" / "3dc"
REST, POWER = EMG / "train" / "3dc_EMG_gesture_0_0.txt", EMG / "test" / "3dc_EMG_gesture_0_7.txt"
MVC = EMG / "train" / "3dc_EMG_gesture_0_7.txt"
LANDMARKS = FIX / "hand_media_landmarks.csv"
SKELETONS = FIX / "skeletons" / "msr3d_small.npz"


def _edit_line(src: Path, dest: Path, line: int, first_value: str) -> Path:
    """``src`` with the first value of 1-based ``line`` replaced."""
    lines = src.read_text().splitlines()
    lines[line - 1] = ",".join([first_value] + lines[line - 1].split(",")[1:])
    dest.write_text("\n".join(lines) + "\n")
    return dest


# ---------------------------------------------------------------------------------------------------- EMG grasp
def test_grasp_without_a_calibration_warns_and_normalises_to_the_recording_itself(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HANDSYN_EMG_CALIBRATION", str(tmp_path / "none.hsm"))
    out = tmp_path / "q.csv"
    assert main(["emg", "grasp", str(POWER), "--rest", str(REST), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    warning = next(ln for ln in cap.err.splitlines() if ln.startswith("handsyn: warning: no MVC calibration"))
    assert "handsyn emg calibrate" in warning and "own strongest contraction" in warning
    assert pd.read_csv(out)["activation"].max() < 3                    # V = 1 at its 95th percentile, not ADC counts
    assert "0 % at a joint limit" in cap.out
    assert main(["emg", "grasp", str(POWER), "-o", str(out)]) == 2     # nothing to measure V against
    assert "no calibration is stored at" in one_error_line(capsys)


def test_grasp_in_raw_units_is_refused_saying_how_to_calibrate(tmp_path, capsys):
    out = tmp_path / "q.csv"
    assert main(["emg", "grasp", str(POWER), "--rest", str(REST), "--raw-activation", "-o", str(out)]) == 2
    err = one_error_line(capsys)
    assert "raw envelope units" in err and "handsyn emg calibrate" in err
    assert not out.exists()


def test_grasp_with_an_mvc_stays_inside_the_limits_without_a_warning(tmp_path, capsys):
    out = tmp_path / "q.csv"
    assert main(["emg", "grasp", str(POWER), "--rest", str(REST), "--max", str(MVC), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert "warning: V(t)" not in cap.err and "x the --max contraction" in cap.out and "0 % at a joint limit" in cap.out
    assert pd.read_csv(out)["activation"].max() < 3


def test_grasp_max_recording_at_rest_names_that_file(tmp_path, capsys):
    assert main(["emg", "grasp", str(POWER), "--rest", str(REST), "--max", str(REST), "-o",
                 str(tmp_path / "q.csv")]) == 2
    assert one_error_line(capsys).startswith(f"handsyn: error: {REST}: the contraction never rises above the rest threshold")


# ------------------------------------------------------------------------------------------------ EMG values
@pytest.mark.parametrize("value, what", [("1e308", "is beyond ±2147483648"), ("inf", "is not a finite number"),
                                         ("nan", "is not a finite number")])
def test_a_huge_or_non_finite_sample_is_an_error_naming_line_and_column(tmp_path, capsys, value, what):
    bad = _edit_line(POWER, tmp_path / "3dc_EMG_gesture_0_7.txt", 5, value)
    out = tmp_path / "env.csv"
    assert main(["emg", "envelope", str(bad), "-o", str(out)]) == 2
    assert f"{bad}: line 5, column 1: value '{value}' {what}" in one_error_line(capsys)
    assert not out.exists()


def test_the_line_number_counts_blank_lines(tmp_path, capsys):
    lines = POWER.read_text().splitlines()
    parts = lines[9].split(",")
    parts[1] = "1e12"
    lines[9] = ",".join(parts)
    p = tmp_path / "gaps.txt"
    p.write_text("\n".join(lines[:3] + ["", ""] + lines[3:]) + "\n")    # line 10 of the data is line 12 here
    assert main(["emg", "envelope", str(p), "--format", "3dc", "-o", str(tmp_path / "e.csv")]) == 2
    assert f"{p}: line 12, column 2: value '1e12' is beyond" in one_error_line(capsys)


def test_library_envelope_refuses_values_that_would_overflow_the_filters():
    x = read_3dc_file(POWER).data.copy()
    x[100, 3] = 1e308
    with pytest.raises(InputError, match=r"out-of-range .* at sample 100, channel 3"):
        linear_envelope(x, rate_hz=1000.0)


# ----------------------------------------------------------------------------------------------- EMG options
def test_filter_order_out_of_range_is_refused_before_any_file_is_read(tmp_path, capsys):
    missing = tmp_path / "not_recorded_yet.txt"
    assert main(["emg", "envelope", str(missing), "--order", "100", "-o", str(tmp_path / "e.csv")]) == 2
    assert "filter order must be an integer from 1 to 12, got 100" in one_error_line(capsys)
    assert main(["emg", "envelope", str(POWER), "--order", "0", "-o", str(tmp_path / "e.csv")]) == 2
    assert "from 1 to 12, got 0" in one_error_line(capsys)


def test_the_highest_order_still_gives_a_finite_envelope(tmp_path):
    out = tmp_path / "e.csv"
    assert main(["emg", "envelope", str(POWER), "--order", "12", "-o", str(out)]) == 0
    env = pd.read_csv(out).iloc[:, 1:].to_numpy()
    assert env.shape == (500, 10) and np.isfinite(env).all() and env.max() > 1


@pytest.mark.parametrize("opt", [["--k", "nan"], ["--k", "-1"], ["--highpass", "inf"], ["--lowpass", "nan"]])
def test_bad_threshold_and_cutoffs_are_refused(tmp_path, capsys, opt):
    out = tmp_path / "e.csv"
    assert main(["emg", "envelope", str(POWER), "--rest", str(REST), *opt, "-o", str(out)]) == 2
    err = one_error_line(capsys)
    assert ("--k must be a finite number >= 0" in err) if opt[0] == "--k" else "cut-off must be a positive" in err
    assert not out.exists()

@pytest.mark.parametrize("cutoff", ["1e-300", "1e-8"])
def test_a_cut_off_too_narrow_to_design_is_refused(tmp_path, capsys, cutoff):
    out = tmp_path / "e.csv"
    assert main(["emg", "envelope", str(POWER), f"--lowpass={cutoff}", "-o", str(out)]) == 2
    assert f"{POWER}: low-pass cut-off {float(cutoff):g} Hz is below 1e-06 of the Nyquist" in one_error_line(capsys)
    assert not out.exists()
    assert main(["emg", "envelope", str(POWER), "--lowpass=0.01", "-o", str(out)]) == 0   # narrow, still designable
    assert np.isfinite(pd.read_csv(out).iloc[:, 1:].to_numpy()).all()


@pytest.mark.parametrize("opt, message", [
    (["--step-ms=0"], "--step-ms must be a number of ms in (0, --window-ms = 250], got 0"),
    (["--step-ms=300"], "--step-ms must be a number of ms in (0, --window-ms = 250], got 300"),
    (["--window-ms=nan"], "--window-ms must be a number of ms in (0, 10000], got nan"),
    (["--window-ms=-200"], "--window-ms must be a number of ms in (0, 10000], got -200"),
])
def test_emg_train_windows_are_checked_before_training(tmp_path, capsys, opt, message):
    out = tmp_path / "m.hsm"
    assert main(["emg", "train", "--data", str(EMG), "--format", "3dc", *opt, "-o", str(out)]) == 2
    assert message in one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("gain", ["1e308", "inf", "-60"])
def test_grasp_gain_out_of_range_is_refused(tmp_path, capsys, gain):
    out = tmp_path / "q.csv"
    assert main(["emg", "grasp", str(POWER), "--rest", str(REST), "--max", str(MVC), f"--gain={gain}",
                 "-o", str(out)]) == 2
    assert "--gain must be a number from 0 to 1e+06 (K of Eq. 9" in one_error_line(capsys)
    assert not out.exists()


@pytest.fixture(scope="module")
def emg_model(tmp_path_factory) -> Path:
    model = tmp_path_factory.mktemp("emg") / "lda.hsm"
    assert main(["emg", "train", "--data", str(EMG), "--format", "3dc", "-o", str(model)]) == 0
    return model


@pytest.mark.parametrize("change, message", [
    ({"classes": [[], 7, 8]}, "classes must be a list of integers"),
    ({"classes": [0, 7, 9]}, "EMG gesture model is inconsistent"),
    ({"rate_hz": 1e9}, "is not a sampling rate"), ({"rate_hz": -1000.0}, "is not a sampling rate"),
    ({"window_ms": 1e308}, "are not 0 < step <= window <= 10000 ms"),
    ({"step_ms": -50.0}, "are not 0 < step <= window <= 10000 ms"),
])
def test_a_malformed_emg_model_is_one_clear_error(tmp_path, capsys, emg_model, change, message):
    m = load_model(emg_model)
    bad = save_model(tmp_path / "bad.hsm", m.kind, m.kind_version, {**m.params, **change}, dict(m.arrays))
    out = tmp_path / "p.csv"
    assert main(["emg", "predict", str(bad), str(EMG / "test"), "--format", "3dc", "-o", str(out)]) == 2
    err = one_error_line(capsys)
    assert f"{bad}: " in err and message in err
    assert not out.exists()
    assert main(["emg", "predict", str(emg_model), str(EMG / "test"), "--format", "3dc", "-o", str(out)]) == 0


def test_the_envelope_csv_is_what_pandas_would_write(tmp_path):
    out = tmp_path / "e.csv"
    assert main(["emg", "envelope", str(POWER), "--rest", str(REST), "-o", str(out)]) == 0
    df = pd.read_csv(out)
    ref = tmp_path / "ref.csv"
    df_full = pd.DataFrame(linear_envelope(read_3dc_file(POWER)), columns=[f"env_ch{i}" for i in range(1, 11)])
    df_full.insert(0, "time_s", np.arange(500) / 1000.0)
    df_full["activation"] = df["activation"]          # V(t) itself is checked in test_emg_cli
    df_full.to_csv(ref, index=False, float_format="%.6g")
    got, want = out.read_text().splitlines(), ref.read_text().splitlines()
    assert got[0] == want[0] and len(got) == len(want) == 501
    assert [ln.rsplit(",", 1)[0] for ln in got] == [ln.rsplit(",", 1)[0] for ln in want]


# ---------------------------------------------------------------------------------------------------------- PLS
@pytest.fixture(scope="module")
def pairs(tmp_path_factory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("pairs")
    h, r = d / "h.csv", d / "r.csv"
    assert main(["pls", "pair", str(LANDMARKS), "--robot", "sr_fingers", "--mapping", "joint",
                 "--human-out", str(h), "--robot-out", str(r)]) == 0
    return h, r


@pytest.mark.parametrize("threshold", ["inf", "nan", "0", "-5"])
def test_pls_fit_refuses_a_threshold_that_is_not_a_positive_number(tmp_path, capsys, pairs, threshold):
    h, r = pairs
    law = tmp_path / "law.hpls"
    assert main(["pls", "fit", "--human", str(h), "--robot", str(r), "-k", "2", "--threshold", threshold,
                 "-o", str(law)]) == 2
    assert "--threshold must be a positive number of degrees" in one_error_line(capsys)
    assert not law.exists()


def test_pls_fit_refuses_a_huge_value_naming_row_line_and_column(tmp_path, capsys, pairs):
    h, r = pairs
    df = pd.read_csv(h)
    df.loc[3, "thumb_mcp"] = 1e308
    bad = tmp_path / "h.csv"
    df.to_csv(bad, index=False)
    assert main(["pls", "fit", "--human", str(bad), "--robot", str(r), "-k", "2", "-o", str(tmp_path / "l")]) == 2
    assert f"{bad}: value 1e+308 at row 4 (line 5), column 'thumb_mcp' is beyond ±1e+06" in one_error_line(capsys)


def test_pls_nan_message_gives_the_file_line(tmp_path, capsys, pairs):
    h, r = pairs
    df = pd.read_csv(r)
    df.loc[2, "rf_j2"] = np.nan
    bad = tmp_path / "r.csv"
    df.to_csv(bad, index=False)
    assert main(["pls", "fit", "--human", str(h), "--robot", str(bad), "-k", "2", "-o", str(tmp_path / "l")]) == 2
    assert "first at row 3 (line 4), column 'rf_j2'" in one_error_line(capsys)


def test_pls_split_column_with_a_missing_value_is_refused_before_fitting(tmp_path, capsys, pairs):
    h, r = pairs
    df = pd.read_csv(h)
    df.insert(0, "subject", [1.0, 1, 2, 2, np.nan, 3, 3, 3])
    bad = tmp_path / "h.csv"
    df.to_csv(bad, index=False)
    law = tmp_path / "law.hpls"
    assert main(["pls", "fit", "--human", str(bad), "--robot", str(r), "-k", "1", "--split-col", "subject",
                 "-o", str(law)]) == 2
    assert "--split-col 'subject' has 1 missing value(s) (first at row 5 (line 6))" in one_error_line(capsys)
    assert not law.exists()


@pytest.mark.parametrize("pandas_meta", [b'{"columns": 5}', b'{"index_columns": 7, "columns": []}', b"[]"])
def test_pls_fit_reads_a_parquet_table_with_damaged_pandas_metadata(tmp_path, capsys, pairs, pandas_meta):
    import pyarrow as pa
    import pyarrow.parquet as pq

    h, r = pairs
    t = pa.Table.from_pandas(pd.read_csv(h), preserve_index=False)
    hp = tmp_path / "h.parquet"
    pq.write_table(t.replace_schema_metadata({**t.schema.metadata, b"pandas": pandas_meta}), hp)
    law = tmp_path / "law.hpls"
    assert main(["pls", "fit", "--human", str(hp), "--robot", str(r), "-o", str(law)]) == 0
    assert PLSControlLaw.load(law).input_names_[0] == "thumb_cmc"


def test_pls_fit_refuses_a_parquet_column_twice_in_one_message(tmp_path, capsys, pairs):
    import pyarrow as pa
    import pyarrow.parquet as pq

    h, r = pairs
    df = pd.read_csv(h)
    t = pa.table([pa.array(df[c]) for c in df.columns[:3]] + [pa.array(df["thumb_mcp"])],
                 names=[*df.columns[:3], "thumb_mcp"])
    hp = tmp_path / "h.parquet"
    pq.write_table(t, hp)
    rows = tmp_path / "r.csv"
    pd.read_csv(r).to_csv(rows, index=False)
    assert main(["pls", "fit", "--human", str(hp), "--robot", str(rows), "-o", str(tmp_path / "law.hpls")]) == 2
    err = one_error_line(capsys)
    assert f"{hp}: cannot read parquet table (Multiple matches for FieldRef.Name(thumb_mcp)" in err
    assert err.count("cannot read") == 1


def test_pls_pair_names_a_world_landmark_cell_that_is_not_a_number(tmp_path, capsys):
    lines = LANDMARKS.read_text().splitlines()
    header = lines[0].split(",")
    col = header.index("wy7")
    cells = lines[3].split(",")
    cells[col] = "0x10"
    lines[3] = ",".join(cells)
    bad = tmp_path / "lm.csv"
    bad.write_text("\n".join(lines) + "\n")
    h, r = tmp_path / "h.csv", tmp_path / "r.csv"
    assert main(["pls", "pair", str(bad), "--robot", "sr_fingers", "--mapping", "joint",
                 "--human-out", str(h), "--robot-out", str(r)]) == 2
    assert f"{bad}: world landmark column wy7 is not numeric at row 3 (line 4): '0x10'" in one_error_line(capsys)
    assert not h.exists() and not r.exists()


def test_pls_library_refuses_values_beyond_any_joint_angle():
    X = np.random.default_rng(0).normal(size=(20, 3))
    Y = X @ np.ones((3, 2))
    X[7, 1] = 1e308
    with pytest.raises(InputError, match=r"human postures hold 1e\+308 at row 7, column 1: beyond"):
        PLSControlLaw(2).fit(X, Y)


_PARAMS = {"input_names": ["a", "b"], "output_names": ["c"], "input_unit": "deg", "output_unit": "rad",
           "n_components": 1, "n_components_used": [1],
           "groups": [{"name": "all", "inputs": ["a", "b"], "outputs": ["c"]}],
           "variance": [{"name": "all", "x": [0.5], "y": [0.5], "joint": [0.5]}],
           "extra": {"training_errors": {"within": 0.5, "threshold": 10.0, "mae": 1.0, "rmse": 2.0, "p95": 3.0,
                                         "histogram": {"edges": ["-inf", "0.0", "inf"], "share": [0.5, 0.5]}}}}


def _law(tmp_path: Path, **change) -> Path:
    params = {**_PARAMS, **change}
    return save_model(tmp_path / "law.hpls", LAW_KIND, 1, params,
                      {"coef": np.ones((2, 1)), "intercept": np.zeros(1)})


def test_pls_report_prints_a_valid_law(tmp_path, capsys):
    assert main(["pls", "report", str(_law(tmp_path))]) == 0
    assert "50.0 % within ±10 deg" in capsys.readouterr().out


@pytest.mark.parametrize("change, message", [
    ({"variance": [{"name": "all", "x": [0.5, 0.1], "y": [0.5], "joint": [0.5]}]}, "has 2 / 1 / 1 x / y / joint"),
    ({"variance": []}, "1 groups but 0 variance entries"),
    ({"n_components": "x"}, "'n_components' must be a component count"),
    ({"n_components_used": [1, 2]}, "'n_components_used' must list one count per group"),
    ({"extra": [1]}, "'extra' must be an object"),
    ({"extra": {"training_errors": {"within": "x"}}}, "training_errors.within must be a finite number"),
    ({"extra": {"training_errors": {**_PARAMS["extra"]["training_errors"],
                                    "histogram": {"edges": ["0"], "share": [1.0]}}}}, "must list 2 bin edges"),
    ({"groups": [{"name": "all", "inputs": "ab", "outputs": ["c"]}]}, "'group inputs' must be a list of names"),
])
def test_pls_report_on_a_malformed_law_file_is_one_clear_error(tmp_path, capsys, change, message):
    law = _law(tmp_path, **change)
    with pytest.raises(ModelFileError, match="malformed pls-control-law file"):
        PLSControlLaw.load(law)
    assert main(["pls", "report", str(law)]) == 2
    assert message in one_error_line(capsys)


# --------------------------------------------------------------------------------------------------------- body
def _npz_members(**replace: bytes | np.ndarray) -> dict[str, bytes]:
    with np.load(SKELETONS) as z:
        arrays = {k: z[k] for k in z.files}
    out = {}
    for k, a in {**arrays, **replace}.items():
        if isinstance(a, bytes):
            out[k + ".npy"] = a
        else:
            b = io.BytesIO()
            np.save(b, a)
            out[k + ".npy"] = b.getvalue()
    return out


def _write_npz(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for n, b in members.items():
            zf.writestr(n, b)
    return path


@pytest.fixture(scope="module")
def body_model(tmp_path_factory) -> Path:
    model = tmp_path_factory.mktemp("body") / "body.hsm"
    assert main(["train", "body", "--data", str(SKELETONS), "--format", "skeleton-npz", "--method", "temporal-lda",
                 "-o", str(model)]) == 0
    return model


def test_a_two_d_label_array_is_refused_before_anything_is_written(tmp_path, capsys, body_model):
    with np.load(SKELETONS) as z:
        labels = z["label"]
    bad = _write_npz(tmp_path / "two_d.npz", _npz_members(label=np.stack([labels, labels], axis=1)))
    out = tmp_path / "out.csv"
    assert main(["predict-seq", str(body_model), str(bad), "--format", "skeleton-npz", "-o", str(out)]) == 2
    assert "'label' must hold one string per sequence (34), got <U13 of shape (34, 2)" in one_error_line(capsys)
    assert not out.exists()


def test_a_member_declaring_a_huge_array_is_refused_from_its_header(tmp_path, capsys):
    head = io.BytesIO()
    npy.write_array_header_1_0(head, {"descr": "<f4", "fortran_order": False, "shape": (8_000_000, 20, 3)})
    bad = _write_npz(tmp_path / "huge.npz", _npz_members(seq005=head.getvalue() + b"\0" * 1024))
    with pytest.raises(InputError, match=r"'seq005' declares shape \(8000000, 20, 3\) of float32 \(1,831 MiB\); a "
                                         r"skeleton-npz file may hold at most 256 MiB"):
        read_skeleton_npz(bad)


@pytest.mark.parametrize("replace, message", [
    ({"seq002": np.full((5, 20, 3), np.inf)}, "seq002 frame 0, joint "),
    ({"label": np.array(["x" * 1000] * 34)}, "the label of seq000 has 1,000 characters (at most 256)"),
    ({"subject": np.ones((34, 2), dtype=int)}, "'subject' must hold one integer per sequence (34)"),
    ({"joints": np.zeros(20)}, "'joints' must be a list of joint names, got float64"),
    ({"seq001": np.ones((5, 20, 3), dtype=complex)}, "seq001 has dtype complex128, expected floats"),
])
def test_skeleton_npz_contents_are_checked(tmp_path, replace, message):
    bad = _write_npz(tmp_path / "bad.npz", _npz_members(**replace))
    with pytest.raises(InputError, match="^" + str(bad).replace("\\", "\\\\") + ": ") as exc:
        read_skeleton_npz(bad)
    assert message in str(exc.value)


def test_a_corrupt_deflate_stream_is_a_clean_error(tmp_path):
    data = bytearray(SKELETONS.read_bytes())
    i = data.find(b"seq003.npy") + 200          # inside that member's compressed data
    data[i:i + 64] = bytes(64)
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(bytes(data))
    with pytest.raises(InputError, match="not a readable .npz file"):
        read_skeleton_npz(bad)


@pytest.mark.parametrize("change, message", [
    ({"joints": list(range(5000))}, "'joints' must list 1 to 100 joint names, got [0, 1, 2"),
    ({"joints": [0] * 20}, "'joints' holds 0, not a snake_case joint name"),
    ({"descriptive_joints": ["Head!"]}, "'descriptive_joints' holds 'Head!', not a snake_case joint name"),
    ({"classes": ["bend", "hand_clap"]}, "it names classes ['bend', 'hand_clap'], its classifier scores ['bend', "),
    ({"classes": ["bend"]}, "it names classes ['bend'], its classifier scores"),
])
def test_a_body_model_with_malformed_joints_is_a_short_clear_error(tmp_path, capsys, body_model, change, message):
    m = load_model(body_model)
    bad = save_model(tmp_path / "bad.hsm", m.kind, m.kind_version, {**m.params, **change}, dict(m.arrays))
    out = tmp_path / "p.csv"
    assert main(["predict-seq", str(bad), str(SKELETONS), "--format", "skeleton-npz", "-o", str(out)]) == 2
    err = one_error_line(capsys)
    assert f"{bad}: corrupt body model ({message}" in err and len(err) < 400


@pytest.mark.parametrize("metadata", [5, 1.5, ["data"], "x"])
def test_a_body_model_with_malformed_metadata_is_one_clear_error(tmp_path, capsys, body_model, metadata):
    m = load_model(body_model)
    bad = save_model(tmp_path / "bad.hsm", m.kind, m.kind_version, {**m.params, "metadata": metadata},
                     dict(m.arrays))
    out = tmp_path / "p.csv"
    assert main(["predict-seq", str(bad), str(SKELETONS), "--format", "skeleton-npz", "-o", str(out)]) == 2
    assert f"{bad}: corrupt body model ('metadata' must be an object" in one_error_line(capsys)
    assert not out.exists()


@pytest.mark.parametrize("value", ["inf", "1e308", "nan"])
def test_msr3d_file_with_a_non_position_names_the_row_frame_and_joint(tmp_path, value):
    """MSRAction3D text files: a coordinate of inf / 1e308 / nan was read and classified (exit 0, a wrong answer)."""
    from handsyn.body.skeletons import read_msr3d

    rows = [[0.1 * j, 0.2, 2.5, 1.0] for _ in range(2) for j in range(20)]
    rows[27][1] = value                                  # frame 2, joint 8
    f = tmp_path / "a01_s01_e01_skeleton3D.txt"
    f.write_text("\n".join(" ".join(str(v) for v in r) for r in rows) + "\n")
    with pytest.raises(InputError, match=r"a01_s01_e01_skeleton3D.txt: data row 28 \(frame 2, joint 8\): .* is not a "
                                         r"position"):
        read_msr3d(tmp_path)


@pytest.mark.parametrize("cutoff, says", [([], "cut-off must be a positive number of Hz, got \\[\\]"),
                                          ("30", "cut-off must be a positive number of Hz, got '30'"),
                                          (True, "got True"), (10 ** 400, "cut-off must be a positive number")])
def test_a_filter_cut_off_that_is_not_a_number_is_one_error(cutoff, says):
    """A model file's cut-off as a list, string, bool or huge int reached np.isfinite (ValueError/TypeError, fuzz)."""
    from handsyn.emg.filters import butter_sos

    with pytest.raises(InputError, match=says):
        butter_sos(4, cutoff, 1000.0, "highpass", source="p1.hsm")
    with pytest.raises(InputError, match="sampling rate must be a positive number of Hz, got 'x'"):
        butter_sos(4, 30.0, "x", "highpass", source="p1.hsm")
