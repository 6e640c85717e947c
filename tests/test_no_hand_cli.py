"""A source with no hand in any frame is an error (exit 2, one line) for ``handsyn landmarks`` and ``handsyn run``
alike; a source where some frames have a hand is not."""
from __future__ import annotations

from pathlib import Path

import pytest
from PIL import Image

import handsyn
from handsyn.capture import detect_landmarks
from handsyn.cli.main import main

MEDIA = Path(handsyn.__file__).parent / "data" / "media"


@pytest.fixture(scope="module")
def photo_without_hand(tmp_path_factory) -> Path:
    # the right half of the bundled victory photo: the person's masked face and shoulder, the hand is on the left
    im = Image.open(MEDIA / "victory.jpg")
    w, h = im.size
    path = tmp_path_factory.mktemp("nohand") / "face_only.jpg"
    im.crop((w // 2 + 10, 0, w, h)).save(path, quality=95)
    table, summary = detect_landmarks(path, num_hands=2, min_detection_confidence=0.3)
    assert summary.frames == 1 and len(table) == 0  # MediaPipe itself finds no hand, even at a lower threshold
    return path


def test_landmarks_without_a_hand_exits_2(photo_without_hand, tmp_path, capsys):
    out = tmp_path / "t.csv"
    assert main(["landmarks", str(photo_without_hand), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"handsyn: error: no hand found in {photo_without_hand}"
    assert not out.exists()


@pytest.mark.parametrize("json_report", [False, True])
def test_run_without_a_hand_exits_2(photo_without_hand, json_report, capsys):
    argv = ["run", "--source", str(photo_without_hand)] + (["--json"] if json_report else [])
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.err.strip().splitlines()[-1] == (f"handsyn: error: no hand found in {photo_without_hand}; "
                                                "the robot held its safe posture")
    assert '"frames_with_hand": 0' in cap.out if json_report else "1 frames, 0 with a hand" in cap.out


def test_run_on_a_photo_with_a_hand_exits_0(capsys):
    assert main(["run", "--source", str(MEDIA / "victory.jpg")]) == 0
    assert "1 frames, 1 with a hand" in capsys.readouterr().out
