"""The Ray backend on a real Ray cluster that this module starts (``ray start --head --block``, 2 CPUs, on
127.0.0.1, its own temp folder) and stops: a partitioned Parquet dataset with each source's one-process rows,
through the library call and through ``handsyn landmarks --ray ADDRESS`` / ``--ray auto``.

Ray is in the ``test`` extra (``make test`` installs it): a missing Ray fails this module, it does not skip it."""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from handsyn.capture import detect_landmarks, iter_frames
from handsyn.capture.ray_batch import expand_sources, ray_detect_landmarks, read_landmark_dataset
from handsyn.cli.main import main
from handsyn.demo import media_path
from handsyn.errors import InputError

# Ray on Linux binds every service to the machine's network address and turns 127.0.0.1 into it; this keeps the
# test cluster and this process on loopback. Ray reads it when it is imported, so it is set before the import.
LOOPBACK_ENV = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
for _k, _v in LOOPBACK_ENV.items():
    os.environ.setdefault(_k, _v)

import ray  # noqa: E402  (after the environment above; in the test extra: pip install '.[test]')

# one xdist worker runs this module (make test: --dist loadgroup), so the suite starts one cluster
pytestmark = pytest.mark.xdist_group("ray")
START_TIMEOUT_S = 240.0     # a loaded 2-core machine takes 15-60 s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """The address of a one-node Ray cluster (2 CPUs, 100 MB object store) that lives for this module."""
    ray_cli = Path(sys.executable).with_name("ray")
    if not ray_cli.exists():
        pytest.skip(f"Ray's command line is not beside {sys.executable}")
    port = _free_port()
    temp_dir = tempfile.mkdtemp(prefix="hsray")   # short: Ray puts Unix sockets under it
    with pytest.MonkeyPatch.context() as mp:
        for k, v in LOOPBACK_ENV.items():
            mp.setenv(k, v)
        mp.delenv("RAY_ADDRESS", raising=False)
        mp.setenv("PYTHONUNBUFFERED", "1")        # its "Ray runtime started" line must reach us while it blocks
        mp.setenv("RAY_GRACEFUL_SHUTDOWN_DRAIN_TIMEOUT_S", "0")   # stop at once when told (default: 30 s drain)
        proc = subprocess.Popen(
            [str(ray_cli), "start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
             "--num-cpus=2", "--object-store-memory=100000000", "--include-dashboard=false",
             "--disable-usage-stats", f"--temp-dir={temp_dir}"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        ready = threading.Event()

        def follow() -> None:
            for line in proc.stdout:       # type: ignore[union-attr]
                lines.append(line)
                if "Ray runtime started" in line:
                    ready.set()
            ready.set()                    # the process ended

        threading.Thread(target=follow, daemon=True).start()
        try:
            ready.wait(START_TIMEOUT_S)
            if proc.poll() is not None or not any("Ray runtime started" in x for x in lines):
                pytest.fail("ray start --head did not start:\n" + "".join(lines[-40:]))
            yield f"127.0.0.1:{port}"
        finally:
            if ray.is_initialized():
                ray.shutdown()
            proc.terminate()               # --block: the head drains and stops the processes it started
            try:
                proc.wait(90)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
            shutil.rmtree(temp_dir, ignore_errors=True)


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


def test_cluster_writes_each_sources_one_process_rows(cluster, sources, tmp_path):
    out = tmp_path / "dataset"
    inputs = [sources / "videos", sources / "photos"]
    rows = ray_detect_landmarks(inputs, out, address=cluster, workers=2, num_hands=1)
    assert not ray.is_initialized()                       # the connection this call opened is closed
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
        ray_detect_landmarks(inputs, out, address=cluster)


def test_cli_ray_auto_writes_the_dataset(cluster, sources, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", cluster)            # --ray auto: the cluster named by $RAY_ADDRESS
    out = tmp_path / "auto"
    rc = main(["landmarks", str(sources / "videos" / "*.mp4"), "--ray", "auto", "--workers", "1",
               "--num-hands", "1", "-o", str(out)])
    out_, err = capsys.readouterr()
    assert rc == 0 and "wrote 24 row(s) to the dataset" in err and out_ == ""
    assert "Running Dataset" not in err                   # Ray Data's stage log stays off a non-terminal
    got = read_landmark_dataset(out)
    assert sorted(set(got["source_id"])) == ["00000", "00001"] and len(got) == 24   # 12 + 12 frames, one hand
    ref = detect_landmarks(sources / "videos" / "b.mp4", num_hands=1)[0]
    b = got[got["source_id"] == "00001"].drop(columns="source_id").reset_index(drop=True)
    for col in ref.columns.drop("source"):
        np.testing.assert_array_equal(b[col].to_numpy(), ref[col].to_numpy(), err_msg=col)


def test_unreachable_address_fails_at_once_naming_it(sources, tmp_path, capsys):
    # ray.init would retry such a connection for ever; the call names the address instead, and writes nothing
    port = _free_port()
    with pytest.raises(InputError, match=rf"nothing listens at 127\.0\.0\.1:{port}"):
        ray_detect_landmarks([sources / "photos"], tmp_path / "a", address=f"127.0.0.1:{port}")
    with pytest.raises(InputError, match="not an address"):
        ray_detect_landmarks([sources / "photos"], tmp_path / "b", address="127.0.0.1:http")
    rc = main(["landmarks", str(sources / "photos"), "--ray", f"ray://127.0.0.1:{port}", "-o", str(tmp_path / "c")])
    assert rc != 0 and f"nothing listens at 127.0.0.1:{port}" in capsys.readouterr().err
    assert not ray.is_initialized() and not any(tmp_path.iterdir())
