"""``handsyn landmarks --workers N``: a folder of images over worker processes gives the one-process table."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from handsyn.capture import read_image
from handsyn.capture.batch import default_workers, detect_landmarks_parallel
from handsyn.cli.main import main
from handsyn.demo import media_path
from handsyn.errors import InputError

PHOTOS = ("pointing_up.jpg", "thumbs_up.jpg", "victory.jpg")


@pytest.fixture(scope="module")
def photo_folder(tmp_path_factory):
    """33 real photos: the three bundled ones, mirrored, rescaled and rotated (hands in different places and
    sizes, left and right), plus a frame with no hand."""
    folder = tmp_path_factory.mktemp("photos")
    k = 0
    for name in PHOTOS:
        rgb = read_image(media_path(name))
        bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        variants = [bgr, bgr[:, ::-1], cv2.rotate(bgr, cv2.ROTATE_90_CLOCKWISE),
                    cv2.rotate(bgr, cv2.ROTATE_90_COUNTERCLOCKWISE)]
        variants += [cv2.resize(bgr, None, fx=s, fy=s) for s in (0.5, 0.7, 1.3)]
        variants += [cv2.copyMakeBorder(bgr, 0, 0, 150, 0, cv2.BORDER_CONSTANT, value=(40, 40, 40)),
                     cv2.copyMakeBorder(bgr, 120, 0, 0, 0, cv2.BORDER_REFLECT),
                     np.ascontiguousarray(bgr[::-1, ::-1]), cv2.GaussianBlur(bgr, (5, 5), 0)]
        for v in variants:
            cv2.imwrite(str(folder / f"img_{k:03d}.png"), np.ascontiguousarray(v))
            k += 1
    cv2.imwrite(str(folder / "img_999_wall.png"), np.full((120, 160, 3), 200, np.uint8))
    return folder


def test_workers_write_the_one_process_csv_byte_for_byte(photo_folder, tmp_path, capsys):
    one, many = tmp_path / "one.csv", tmp_path / "many.csv"
    assert main(["landmarks", str(photo_folder), "-o", str(one), "--workers", "1", "--fps", "10"]) == 0
    err_one = capsys.readouterr().err
    assert main(["landmarks", str(photo_folder), "-o", str(many), "--workers", "2", "--fps", "10"]) == 0
    err_many = capsys.readouterr().err
    assert "34 frame(s)" in err_one and "34 frame(s)" in err_many
    data = one.read_bytes()
    assert data == many.read_bytes()
    assert data.count(b"\n") > 30            # most variants have a hand: real rows, not an empty table


def test_parallel_table_equals_detect_landmarks_with_max_frames(photo_folder):
    from handsyn.capture import detect_landmarks
    ref, ref_sum = detect_landmarks(photo_folder, num_hands=1, max_frames=7)
    got, got_sum = detect_landmarks_parallel(photo_folder, workers=3, num_hands=1, max_frames=7, min_per_worker=2)
    assert got_sum.frames == ref_sum.frames == 7 and got_sum.hands == ref_sum.hands
    assert got.equals(ref)


def test_bad_workers_and_a_video_stays_in_one_process(capsys, tmp_path):
    assert default_workers() >= 1
    with pytest.raises(InputError, match="workers must be at least 1"):
        detect_landmarks_parallel(media_path("victory.jpg"), workers=0)
    rc = main(["landmarks", str(media_path("victory.jpg")), "-o", str(tmp_path / "x.csv"), "--workers", "0"])
    assert rc == 2 and "--workers must be at least 1, got 0" in capsys.readouterr().err
    table, summary = detect_landmarks_parallel(media_path("human_hand_video.mp4"), workers=4, num_hands=1,
                                               max_frames=5)
    assert summary.mode == "video" and list(table["frame"]) == list(range(5))


def test_several_inputs_need_ray(capsys, tmp_path):
    rc = main(["landmarks", str(media_path("victory.jpg")), str(media_path("thumbs_up.jpg")), "-o",
               str(tmp_path / "x.csv")])
    assert rc == 2 and "2 inputs given; without --ray" in capsys.readouterr().err


def test_expand_sources_takes_the_one_video_extension_list(tmp_path):
    """Ray's work items: a folder of videos gives its videos (every suffix of ``VIDEO_EXTENSIONS``, the one list
    the synergy inputs use too), a folder of images is one source, a glob gives its files."""
    from handsyn.capture import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS
    from handsyn.capture.ray_batch import expand_sources
    from handsyn.synergies.inputs import demonstration_profile
    videos, photos = tmp_path / "videos", tmp_path / "photos"
    videos.mkdir()
    photos.mkdir()
    for i, ext in enumerate(sorted(VIDEO_EXTENSIONS)):
        (videos / f"clip{i}{ext.upper() if i % 2 else ext}").write_bytes(b"")
    (videos / "notes.txt").write_text("not a video")
    (photos / "a.jpg").write_bytes(b"")
    got = expand_sources([videos, photos, str(videos / "clip0*")])
    assert got == sorted([str(p) for p in videos.iterdir() if p.suffix != ".txt"] + [str(photos)])
    assert len(got) == len(VIDEO_EXTENSIONS) + 1 and ".m4v" in VIDEO_EXTENSIONS
    assert not VIDEO_EXTENSIONS & IMAGE_EXTENSIONS
    with pytest.raises(InputError, match="matches no file"):
        expand_sources([str(tmp_path / "*.avi")])
    with pytest.raises(InputError, match="no such file"):
        expand_sources([tmp_path / "nope"])
    unknown = tmp_path / "clip.xyz"
    unknown.write_bytes(b"")
    with pytest.raises(InputError, match="or a video \\(" + ", ".join(sorted(VIDEO_EXTENSIONS)) + "\\)"):
        demonstration_profile(unknown, 50)
