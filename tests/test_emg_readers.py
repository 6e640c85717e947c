"""EMG file readers on real recordings (fixtures and, when present, the full 3DC and Myo data) and bad files."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_path

from handsyn.emg.readers import (
    THREEDC_CLASSES,
    detect_emg_format,
    list_emg_files,
    read_3dc_file,
    read_emg_file,
    read_myo_file,
)
from handsyn.errors import InputError

FIX = Path(__file__).parent / "fixtures" / "emg"
POWER = FIX / "3dc" / "train" / "3dc_EMG_gesture_0_7.txt"
MYO = FIX / "myo" / "7.txt"


def test_3dc_file_reads_every_sample_with_cycle_and_class_from_its_name():
    rec = read_3dc_file(POWER)
    expected = np.loadtxt(POWER, delimiter=",")          # independent parser
    assert rec.data.shape == (500, 10) and rec.rate_hz == 1000.0
    np.testing.assert_array_equal(rec.data, expected)
    assert (rec.cycle, rec.label) == (0, 7) and THREEDC_CLASSES[rec.label] == "power_grip"
    assert rec.channel_names == tuple(f"ch{i}" for i in range(1, 11)) and rec.duration_s == 0.5


def test_myo_file_keeps_per_sample_labels_and_names_the_gesture():
    rec = read_myo_file(MYO)
    raw = np.loadtxt(MYO, delimiter=",")
    assert rec.data.shape == (400, 8) and rec.rate_hz == 200.0 and rec.full_scale == (-128.0, 127.0)
    np.testing.assert_array_equal(rec.data, raw[:, :8])
    np.testing.assert_array_equal(rec.sample_labels, raw[:, 8].astype(int))
    assert rec.label == 7 and set(np.unique(rec.sample_labels)) == {0, 7}


def test_format_is_detected_from_the_name_or_the_values_per_line(tmp_path):
    assert detect_emg_format(POWER) == "3dc" and detect_emg_format(MYO) == "myo"
    other = tmp_path / "session.csv"
    other.write_text(POWER.read_text())
    assert detect_emg_format(other) == "3dc"
    assert read_emg_file(other).label is None
    odd = tmp_path / "odd.txt"
    odd.write_text("1,2,3\n4,5,6\n")
    with pytest.raises(InputError, match=r"odd.txt: cannot tell the EMG format from 3 values per line"):
        detect_emg_format(odd)


def test_wrong_channel_count_names_the_file_and_the_line(tmp_path):
    lines = POWER.read_text().splitlines()
    lines[41] = ",".join(lines[41].split(",")[:9])          # one channel missing on line 42
    bad = tmp_path / "3dc_EMG_gesture_0_7.txt"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"3dc_EMG_gesture_0_7.txt: line 42 has 9 values, expected 10"):
        read_3dc_file(bad)
    with pytest.raises(InputError, match=r"line 1 has 9 values, expected 10"):   # a Myo file read as 3DC
        read_emg_file(MYO, "3dc")


def test_non_numbers_empty_files_and_bad_labels_are_errors(tmp_path):
    bad = tmp_path / "a.txt"
    bad.write_text("1,2,3,4,5,6,7,8,9,10\n1,2,x3,4,5,6,7,8,9,10\n")
    with pytest.raises(InputError, match=r"a.txt: line 2: 'x3' is not a number"):
        read_3dc_file(bad)
    empty = tmp_path / "3dc_EMG_gesture_0_1.txt"
    empty.write_text("\n")
    with pytest.raises(InputError, match="no EMG samples"):
        read_3dc_file(empty)
    label = tmp_path / "3.txt"
    label.write_text("1,2,3,4,5,6,7,8,0\n1,2,3,4,5,6,7,8,9\n")
    with pytest.raises(InputError, match=r"3.txt: sample 1 has label 9; Myo labels are 0-7"):
        read_myo_file(label)
    with pytest.raises(InputError, match="EMG file not found"):
        read_3dc_file(tmp_path / "missing.txt")
    with pytest.raises(InputError, match="not a 3DC file name|class 12 is not one of 0-10"):
        list_emg_files(_folder_with(tmp_path / "d", "3dc_EMG_gesture_0_12.txt"), "3dc")


def _folder_with(folder: Path, name: str) -> Path:
    folder.mkdir()
    (folder / name).write_text(POWER.read_text())
    return folder


def test_myo_glued_lines_are_skipped_with_a_warning_and_labels_may_carry_spaces(tmp_path, caplog):
    lines = MYO.read_text().splitlines()
    glued = lines[10] + lines[11]                         # two samples without the newline: 17 fields
    lines = lines[:10] + [glued] + lines[12:]
    lines[20] = lines[20].rsplit(",", 1)[0] + ", " + lines[20].rsplit(",", 1)[1]
    f = tmp_path / "7.txt"
    f.write_text("\r\n".join(lines) + "\r\n")
    with caplog.at_level(logging.WARNING):
        rec = read_myo_file(f)
    assert rec.n_samples == 398 and rec.skipped_lines == 1
    assert "skipped 1 malformed line(s)" in caplog.text and "line 11" in caplog.text


def test_listing_a_folder_finds_cycles_and_classes():
    infos = list_emg_files(FIX / "3dc", "3dc")
    assert len(infos) == 9
    assert sorted((i.cycle, i.label) for i in infos if i.path.parent.name == "train") == [
        (0, 0), (0, 7), (0, 8), (1, 0), (1, 7), (1, 8)]
    assert [i.label for i in list_emg_files(FIX / "myo", "myo")] == [7]


@pytest.mark.shared_data
def test_every_real_3dc_file_has_ten_channels_and_four_cycles_of_eleven_classes():
    root = shared_path("emg_3dc")
    for part in ("Participant1", "Participant2"):
        for split in ("train", "test"):
            infos = list_emg_files(root / part / split, "3dc")
            assert sorted((i.cycle, i.label) for i in infos) == [(c, k) for c in range(4) for k in range(11)]
    rec = read_3dc_file(infos[0].path)
    assert rec.n_channels == 10 and 4.0 < rec.duration_s < 6.5


@pytest.mark.shared_data
def test_real_myo_files_alternate_rest_and_the_gesture_every_five_seconds():
    root = shared_path("emg_myo", "_readings_right_hand")
    rec = read_myo_file(root / "10101-2" / "5.txt")
    assert rec.n_channels == 8 and rec.label == 5 and 55 < rec.duration_s < 65
    changes = np.flatnonzero(np.diff(rec.sample_labels) != 0)
    np.testing.assert_allclose(np.diff(changes) / rec.rate_hz, 5.0, atol=0.3)
