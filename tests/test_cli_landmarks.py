"""``handsyn landmarks``: tables from images, folders and videos; one clear error line for bad input."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import cv2
import numpy as np
import pandas as pd
import pytest

from handsyn.capture import HandLandmarkDetector, read_image
from handsyn.cli.main import main
from handsyn.datasets import landmarks_array, read_landmark_table, world_landmarks_array
from handsyn.demo import media_path


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_landmarks_csv_round_trip_matches_python_api(capsys, tmp_path):
    photo = media_path("victory.jpg")
    out = tmp_path / "victory.csv"
    rc, _, err = _run(capsys, "landmarks", str(photo), "-o", str(out))
    assert rc == 0
    assert "1 frame(s), 1 with a hand (100.0 %)" in err and f"wrote 1 row(s) to {out}" in err
    table = read_landmark_table(out)
    assert len(table) == 1 and table.loc[0, "handedness"] == "Right"
    assert (table.loc[0, "image_width"], table.loc[0, "image_height"]) == (418, 418)
    with HandLandmarkDetector(mode="image") as det:
        (hand,) = det.detect(read_image(photo))
    # the CSV carries full float precision: the values are exactly those of the Python API
    assert np.array_equal(landmarks_array(table)[0], hand.landmarks)
    assert np.array_equal(world_landmarks_array(table)[0], hand.world_landmarks)


def test_landmarks_folder_to_parquet(capsys, tmp_path):
    folder = tmp_path / "photos"
    folder.mkdir()
    for name in ("thumbs_up.jpg", "pointing_up.jpg"):
        shutil.copyfile(media_path(name), folder / name)
    cv2.imwrite(str(folder / "wall.png"), np.full((100, 100, 3), 128, np.uint8))  # a frame without a hand
    out = tmp_path / "photos.parquet"
    rc, _, err = _run(capsys, "landmarks", str(folder), "-o", str(out), "--num-hands", "1", "--fps", "2")
    assert rc == 0 and "3 frame(s), 2 with a hand" in err
    table = pd.read_parquet(out)
    assert [os.path.basename(s) for s in table["source"]] == ["pointing_up.jpg", "thumbs_up.jpg"]
    assert list(table["frame"]) == [0, 1] and list(table["timestamp_ms"]) == [0.0, 500.0]
    assert list(table["handedness"]) == ["Left", "Right"]


def test_landmarks_video_with_max_frames(capsys, tmp_path):
    out = tmp_path / "video.csv"
    rc, _, err = _run(capsys, "landmarks", str(media_path("human_hand_video.mp4")), "-o", str(out),
                      "--max-frames", "15", "--num-hands", "1")
    assert rc == 0 and "15 frame(s), 15 with a hand" in err and "video 30 fps" in err
    table = read_landmark_table(out)
    assert list(table["frame"]) == list(range(15))
    assert np.allclose(table["timestamp_ms"], np.arange(15) * 1000 / 30)


@pytest.mark.parametrize("case", ["missing", "text_as_mp4", "no_hand", "bad_suffix", "bad_model"])
def test_bad_input_one_error_line(capsys, tmp_path, case):
    out = tmp_path / "out.csv"
    if case == "missing":
        argv, expect = [str(tmp_path / "nope.jpg")], "nope.jpg: no such file or folder"
    elif case == "text_as_mp4":
        fake = tmp_path / "clip.mp4"
        fake.write_text("hello\n")
        argv, expect = [str(fake)], "clip.mp4: cannot open as a video"
    elif case == "no_hand":
        blank = tmp_path / "blank.png"
        cv2.imwrite(str(blank), np.full((240, 320, 3), 255, np.uint8))
        argv, expect = [str(blank)], f"no hand found in {blank}"
    elif case == "bad_suffix":
        argv, expect = [str(media_path("victory.jpg"))], "unknown table format '.xlsx'"
        out = tmp_path / "out.xlsx"
    else:
        bad = tmp_path / "hand_landmarker.task"
        bad.write_bytes(b"not a model")
        argv, expect = [str(media_path("victory.jpg")), "--model", str(bad)], "failed its checksum"
    rc, stdout, err = _run(capsys, "landmarks", *argv, "-o", str(out))
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("handsyn: error: ") and expect in lines[0], err
    assert not out.exists()  # nothing half-written


def test_console_script_no_hand_prints_exactly_one_line(tmp_path):
    """The real command: MediaPipe's native start-up logging must not bury the error line."""
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.zeros((120, 160, 3), np.uint8))
    entry = "import sys; from handsyn.cli.main import main; sys.exit(main())"  # what the console script runs
    r = subprocess.run([sys.executable, "-c", entry, "landmarks", str(blank), "-o", str(tmp_path / "t.csv")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"handsyn: error: no hand found in {blank}"]
    assert r.stdout == ""
