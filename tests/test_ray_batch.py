"""The Ray backend: a local Ray cluster started by the test, a partitioned Parquet dataset with each source's
one-process rows. Skips, saying why, when Ray is not installed (it is the optional extra ``handsyn[ray]``)."""
from __future__ import annotations

import shutil

import cv2
import numpy as np
import pandas as pd
import pytest

from handsyn.capture import detect_landmarks, iter_frames
from handsyn.capture.ray_batch import expand_sources, ray_detect_landmarks, read_landmark_dataset
from handsyn.demo import media_path
from handsyn.errors import InputError

ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'handsyn[ray]')")


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    """Two short real videos (frames of the bundled video, re-encoded) and a folder of the bundled photos."""
    root = tmp_path_factory.mktemp("sources")
    videos = root / "videos"
    videos.mkdir()
    for name, start in (("a.mp4", 0), ("b.mp4", 300)):
        out = None
        for f in iter_frames(media_path("human_hand_video.mp4")):
            if f.index < start:
                continue
            if f.index >= start + 12:
                break
            bgr = cv2.resize(cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR), (640, 360))
            if out is None:
                out = cv2.VideoWriter(str(videos / name), cv2.VideoWriter_fourcc(*"mp4v"), 30, (640, 360))
            out.write(bgr)
        out.release()
    photos = root / "photos"
    photos.mkdir()
    for name in ("pointing_up.jpg", "thumbs_up.jpg", "victory.jpg"):
        shutil.copyfile(media_path(name), photos / name)
    return root


def test_expand_sources(sources):
    got = expand_sources([sources / "videos", sources / "photos", str(sources / "videos" / "*.mp4")])
    assert got == sorted([str(sources / "videos" / "a.mp4"), str(sources / "videos" / "b.mp4"),
                          str(sources / "photos")])
    with pytest.raises(InputError, match="matches no file"):
        expand_sources([str(sources / "*.avi")])
    with pytest.raises(InputError, match="no such file"):
        expand_sources([sources / "nope"])


def test_local_cluster_writes_each_sources_one_process_rows(sources, tmp_path):
    out = tmp_path / "dataset"
    inputs = [sources / "videos", sources / "photos"]
    rows = ray_detect_landmarks(inputs, out, address=None, workers=2, num_hands=1,
                                ray_init={"num_cpus": 2, "object_store_memory": 100 * 1024 ** 2})
    assert not ray.is_initialized()                       # the cluster this call started is shut down
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["source_id=00000", "source_id=00001",
                                                                   "source_id=00002"]
    got = read_landmark_dataset(out)
    assert len(got) == rows
    refs = [detect_landmarks(s, num_hands=1)[0] for s in expand_sources(inputs)]
    ref = pd.concat(refs, ignore_index=True)
    assert len(ref) == rows > 20
    assert list(got["source"].astype(str)) == list(ref["source"])
    for col in ref.columns.drop("source"):
        np.testing.assert_array_equal(got[col].to_numpy(), ref[col].to_numpy(), err_msg=col)
    with pytest.raises(InputError, match="not an empty folder"):
        ray_detect_landmarks(inputs, out, address=None)


def test_cli_ray_local_writes_the_dataset(sources, tmp_path, capsys):
    from handsyn.cli.main import main
    out = tmp_path / "cli_dataset"
    rc = main(["landmarks", str(sources / "videos" / "*.mp4"), "--ray", "local", "--workers", "1",
               "--num-hands", "1", "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 0 and "row(s) to the dataset" in err
    got = read_landmark_dataset(out)
    assert sorted(set(got["source_id"])) == ["00000", "00001"] and len(got) == 24   # 12 + 12 frames, one hand
