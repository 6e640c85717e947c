"""Data readers (SHREC'17 folders, landmark CSV / Parquet tables, Kazuhito keypoint.csv, point_history.csv,
asl_letters.csv): every mutated file gives a clean error or a valid result, and the CLI keeps errors short."""
from __future__ import annotations

import gzip
import io
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from _fuzz import FUZZ, MAX_MESSAGE, clean_or_valid, mutated
from conftest import shared_path
from hypothesis import given
from hypothesis import strategies as st

from handsyn.cli.main import MAX_ERROR_CHARS, main
from handsyn.datasets.autodetect import read_any_landmark_table
from handsyn.datasets.landmark_table import read_landmark_table
from handsyn.datasets.point_history import read_point_history
from handsyn.datasets.public import read_asl_letters
from handsyn.datasets.shrec17 import read_shrec17
from handsyn.errors import HandsynError, InputError

FIX = Path(__file__).parent / "fixtures"
TABLE = (FIX / "hand_media_landmarks.csv").read_bytes()
KEYPOINTS = (FIX / "static" / "keypoint_sample.csv").read_bytes()
ASL = (FIX / "static" / "asl_letters_sample.csv").read_bytes()
_rng = np.random.default_rng(0)
HISTORY = "".join(f"{i % 4}," + ",".join(f"{v:.4f}" for v in _rng.normal(0, 0.1, 32)) + "\n"
                  for i in range(12)).encode()


def _write(tmp: Path, name: str, data: bytes) -> Path:
    p = tmp / name
    p.write_bytes(data)
    return p


@FUZZ
@given(st.sampled_from(("table", "keypoints", "asl")).flatmap(
    lambda k: st.tuples(st.just(k), mutated({"table": TABLE, "keypoints": KEYPOINTS, "asl": ASL}[k]))))
def test_mutated_csv_tables(tmp_path_factory, case):
    kind, data = case
    p = _write(tmp_path_factory.mktemp("t"), "t.csv", data)
    reader = {"table": read_landmark_table, "keypoints": read_any_landmark_table, "asl": read_asl_letters}[kind]
    out = clean_or_valid(lambda: reader(p))
    if isinstance(out, pd.DataFrame):
        assert len(out) > 0 and {"x0", "y20"} <= set(out.columns)


@FUZZ
@given(mutated(HISTORY), st.booleans())
def test_mutated_point_history(tmp_path_factory, data, broken_labels):
    tmp = tmp_path_factory.mktemp("h")
    p = _write(tmp, "point_history.csv", data)
    if broken_labels:
        _write(tmp, "point_history_classifier_label.csv", b"Stop\n\xff\xfeMove\n")
    out = clean_or_valid(lambda: read_point_history(p))
    if not isinstance(out, HandsynError):
        assert out.points.shape[1:] == (16, 2) and np.isfinite(out.points).all()


def _parquet(df: pd.DataFrame, meta: bytes | None = None) -> bytes:
    t = pa.Table.from_pandas(df, preserve_index=False)
    if meta is not None:
        t = t.replace_schema_metadata({**(t.schema.metadata or {}), b"pandas": meta})
    buf = io.BytesIO()
    pq.write_table(t, buf)
    return buf.getvalue()


_META = json.loads(pa.Table.from_pandas(pd.read_csv(io.BytesIO(TABLE)), preserve_index=False)
                   .schema.metadata[b"pandas"])
_JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.text(max_size=6),
                     lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                                  max_size=3), max_leaves=6)


@FUZZ.__class__(FUZZ, max_examples=30)
@given(st.data())
def test_parquet_with_mutated_pandas_metadata(tmp_path_factory, data):
    """pandas' schema metadata retyped anywhere: the columns are still read, or a clean error."""
    meta = json.loads(json.dumps(_META))
    key = data.draw(st.sampled_from(["columns", "index_columns", "column_indexes", "pandas_version", "col"]))
    if key == "col":
        col = data.draw(st.sampled_from(meta["columns"]))
        col[data.draw(st.sampled_from(sorted(col)))] = data.draw(_JSON)
    else:
        meta[key] = data.draw(_JSON)
    p = _write(tmp_path_factory.mktemp("p"), "t.parquet",
               _parquet(pd.read_csv(io.BytesIO(TABLE)), json.dumps(meta).encode()))
    out = clean_or_valid(lambda: read_landmark_table(p))
    if isinstance(out, pd.DataFrame):
        assert len(out) == 8 and np.isfinite(out["x0"].to_numpy(dtype=float)).all()


@pytest.mark.parametrize("meta", [b'{"columns": [{"name": "x0"}]}', b"[]", b'{"columns": 5}', b"\xff"])
def test_damaged_pandas_metadata_is_ignored(tmp_path, meta):
    df = pd.read_csv(io.BytesIO(TABLE))
    p = _write(tmp_path, "t.parquet", _parquet(df, meta))
    back = read_landmark_table(p)
    pd.testing.assert_frame_equal(back[df.columns].reset_index(drop=True), df)


@FUZZ
@given(mutated(_parquet(pd.read_csv(io.BytesIO(TABLE)))))
def test_mutated_parquet_bytes(tmp_path_factory, data):
    clean_or_valid(lambda: read_landmark_table(_write(tmp_path_factory.mktemp("p"), "t.parquet", data)))


# -- SHREC'17 -------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shrec(tmp_path_factory) -> Path:
    """Four real SHREC'17 recordings copied into a folder with their index lines."""
    src = shared_path("shrec17")
    root = tmp_path_factory.mktemp("shrec")
    keep = [ln for ln in (src / "train_gestures.txt").read_text().splitlines()
            if ln.split()[:3] in (["1", "1", "2"], ["5", "1", "2"])][:4]
    for ln in keep:
        rel = "gesture_{}/finger_{}/subject_{}/essai_{}".format(*ln.split()[:4])
        (root / rel).mkdir(parents=True)
        shutil.copy(src / rel / "skeletons_world.txt.gz", root / rel)
    (root / "train_gestures.txt").write_text("\n".join(keep) + "\n")
    return root


def _copy(shrec: Path, tmp: Path) -> tuple[Path, Path]:
    root = tmp / "s"
    shutil.copytree(shrec, root)
    return root, sorted(root.rglob("skeletons_world.txt.gz"))[0]


@FUZZ.__class__(FUZZ, max_examples=40)
@given(st.data())
def test_mutated_shrec_folders(shrec, tmp_path_factory, data):
    root, skel = _copy(shrec, tmp_path_factory.mktemp("s"))
    what = data.draw(st.sampled_from(("index", "gzip", "text")))
    if what == "index":
        index = root / "train_gestures.txt"
        index.write_bytes(data.draw(mutated(index.read_bytes())))
    elif what == "gzip":
        skel.write_bytes(data.draw(mutated(skel.read_bytes())))
    else:
        text = gzip.decompress(skel.read_bytes())
        skel.write_bytes(gzip.compress(data.draw(mutated(text[:20_000]))))
    out = clean_or_valid(lambda: read_shrec17(root))
    if isinstance(out, list):
        assert all(s.skeleton.shape[1:] == (22, 3) and np.isfinite(s.skeleton).all() for s in out)


def test_corrupt_gzip_stream(shrec, tmp_path):
    root, skel = _copy(shrec, tmp_path)
    data = bytearray(skel.read_bytes())
    data[len(data) // 2:len(data) // 2 + 8] = b"\x00" * 8  # damages the deflate stream, header intact
    skel.write_bytes(bytes(data))
    with pytest.raises(InputError, match="skeletons_world.txt.gz: cannot read skeleton file"):
        read_shrec17(root)


def test_non_utf8_index_file(shrec, tmp_path):
    root, _ = _copy(shrec, tmp_path)
    index = root / "train_gestures.txt"
    index.write_bytes(b"\xff\xfe" + index.read_bytes())
    with pytest.raises(InputError, match=r"train_gestures.txt: line \d+: SHREC'17 index file is not UTF-8 text \(byte 0x"):
        read_shrec17(root)


def test_index_numbers_too_long_for_a_file_name(shrec, tmp_path):
    root, _ = _copy(shrec, tmp_path)
    index = root / "train_gestures.txt"
    index.write_text("1 1 2 " + "9" * 300 + " 1 1 77\n")
    with pytest.raises(InputError, match="must be numbers 0..9999"):
        read_shrec17(root)


# -- the CLI's error line -------------------------------------------------------------------------------------
def test_a_megabyte_cell_gives_a_short_error(tmp_path, capsys):
    df = pd.read_csv(io.BytesIO(TABLE))
    df["x3"] = df["x3"].astype(object)
    df.loc[2, "x3"] = "A" * 1_000_000
    p = tmp_path / "cell.csv"
    df.to_csv(p, index=False)
    assert main(["recognize", str(p), "-o", str(tmp_path / "out.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: ")
    assert "column x3 is not numeric at data row 3 (line 4 of a CSV, its header line 1): 'AAAA" in err
    assert len(err) < 300 and not (tmp_path / "out.csv").exists()


def test_cli_caps_any_error_message(tmp_path, capsys):
    """The safety net: a message longer than MAX_ERROR_CHARS (here through a 3,000-character path) is cut."""
    d = tmp_path
    for i in range(15):
        d = d / (f"{i:02d}" + "d" * 198)
    d.mkdir(parents=True)
    p = d / "robot.yaml"
    p.write_text("name: x\njoints: [{name: a, lower: 1, upper: 0, velocity: 1}]\n")
    assert main(["robots", "show", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"handsyn: error: {tmp_path}") and err.rstrip().endswith("…")
    assert len(err.rstrip()) == len("handsyn: error: ") + MAX_ERROR_CHARS <= MAX_MESSAGE + 16


def test_cli_file_name_too_long(capsys):
    name = "m" * 300 + ".hsm"
    assert main(["predict", name, str(FIX / "hand_media_landmarks.csv"), "-o", "/tmp/never.csv"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: mmmm") and err.rstrip().endswith("…: file name too long")
    assert len(err) < 200


def test_ids_past_the_label_file_are_named_by_number_and_errors_stay_short(tmp_path):
    """Class ids beyond the label file are classes of their own; a bad id's message never echoes the label file."""
    p = _write(tmp_path, "point_history.csv", HISTORY)
    _write(tmp_path, "point_history_classifier_label.csv", b"Stop\n" + b"[" * 100_000 + b"\n")
    ph = read_point_history(p)
    assert ph.class_names[0] == "Stop" and ph.class_names[2:] == ("2", "3")
    assert sorted(set(ph.class_ids.tolist())) == [0, 1, 2, 3]
    bad = _write(tmp_path, "point_history.csv", HISTORY.replace(b"\n2,", b"\n2.5,", 1))
    with pytest.raises(InputError, match=r"row 3 has class id 2.5; class ids are whole numbers >= 0") as info:
        read_point_history(bad)
    assert len(str(info.value)) < 400


@pytest.mark.parametrize("value", [np.nan, 0.0, -640.0, np.inf])
def test_image_sizes_must_be_positive_pixels(tmp_path, value):
    """A NaN image width used to pass the table check and fail inside the classifier's predict_proba."""
    df = pd.read_csv(io.BytesIO(TABLE))
    df["image_width"] = df["image_width"].astype(float)
    df.loc[3, "image_width"] = value
    p = tmp_path / "t.parquet"
    df.to_parquet(p, index=False)
    with pytest.raises(InputError, match=r"t.parquet: column image_width must hold image sizes in pixels \(> 0\); "
                                         r"data row 4: "):
        read_landmark_table(p)


def test_absurd_finite_coordinates_are_refused(tmp_path):
    """1e308 is finite, but normalising it overflowed to NaN inside the classifier's predict_proba."""
    df = pd.read_csv(io.BytesIO(TABLE))
    df["y4"] = 1e308
    p = tmp_path / "t.parquet"
    df.to_parquet(p, index=False)
    with pytest.raises(InputError, match=r"value 1e\+308 in column y4 at data row 1 is not a landmark coordinate"):
        read_landmark_table(p)
