"""Issue 18: what a person running ``handsyn run`` (and using the Python API) sees when something goes wrong."""
from __future__ import annotations

import io
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from handsyn.cli.main import main
from handsyn.demo import media_path

PROGRESS = re.compile(r"^frame \d+(/\d+)?  \d+\.\d fps  gesture \S+")


# --- handsyn run: the link goes away mid-run ------------------------------------------------------------------------

def _read_lines(stream, out: queue.Queue, proc: subprocess.Popen) -> None:
    """Each line with whether the process was still running when it arrived."""
    for line in stream:
        out.put((line.rstrip("\n"), proc.poll() is None))
    out.put((None, False))


def _wait_for(lines: queue.Queue, pattern: str, seen: list[str], deadline: float) -> bool:
    """Read lines until one matches ``pattern``; returns whether the run was alive then."""
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            pytest.fail(f"no line matching {pattern!r} in time; stderr so far:\n" + "\n".join(seen))
        try:
            line, alive = lines.get(timeout=left)
        except queue.Empty:
            continue
        if line is None:
            pytest.fail(f"the run ended before a line matching {pattern!r}; stderr:\n" + "\n".join(seen))
        seen.append(line)
        if re.search(pattern, line):
            return alive


@pytest.mark.slow
def test_run_says_link_lost_at_once_shows_the_reconnect_and_exits_3_when_commands_were_lost():
    """A real robot server (the link's CommandServer) stops while ``handsyn run`` drives it, then comes back on
    the same port: the run says "link ... lost" while it runs, then "reconnected", and ends with exit 3 and a line
    saying how many commands were lost (it used to print nothing until the end, then exit 0)."""
    from handsyn.cli.run import EXIT_COMMANDS_LOST
    from handsyn.link import CommandServer, ServerThread
    from handsyn.robots import load_robot

    spec = load_robot("mitra")
    srv = ServerThread(CommandServer(spec, stale_timeout=5.0)).start()
    port = srv.port
    proc = subprocess.Popen(
        [sys.executable, "-m", "handsyn.cli.main", "run", "--source", str(media_path("human_hand_video.mp4")),
         "--robot", "mitra", "--mapping", "joint", "--link", f"tcp://127.0.0.1:{port}", "--realtime"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_read_lines, args=(proc.stderr, lines, proc), daemon=True).start()
    seen: list[str] = []
    deadline = time.monotonic() + 90
    try:
        _wait_for(lines, r"link up \(\d+ sent", seen, deadline)     # the progress line shows the link up
        first = srv.server
        while srv.call(lambda: first.counts["joint_command"]) < 5:   # and the server's loop is serving it
            assert time.monotonic() < deadline and proc.poll() is None, "\n".join(seen)
            time.sleep(0.05)
        srv.stop()                                                  # the robot server goes away
        assert _wait_for(lines, r"^handsyn: link tcp://127\.0\.0\.1:\d+ lost", seen, deadline), \
            "'link lost' must be said while the run goes on, not at its end"
        assert _wait_for(lines, r"link down \(", seen, deadline)
        srv = ServerThread(CommandServer(spec, port=port, stale_timeout=5.0)).start()   # ... and comes back
        assert _wait_for(lines, r"^handsyn: link tcp://127\.0\.0\.1:\d+ reconnected \(reconnect 1;", seen, deadline)
        proc.send_signal(signal.SIGTERM)                            # end the run cleanly
        proc.wait(max(deadline - time.monotonic(), 5))
        out = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
        srv.stop()
    while (line := lines.get(timeout=10)[0]) is not None:      # the rest of stderr, to its end
        seen.append(line)
    assert proc.returncode == EXIT_COMMANDS_LOST == 3, "\n".join(seen)
    summary = [s for s in seen if "commands were not sent" in s]
    assert len(summary) == 1 and re.match(r"handsyn: \d+ of \d+ commands were not sent: the link went down 1 "
                                          r"time\(s\), 1 reconnect\(s\) \(exit 3\)", summary[0]), seen
    assert re.search(r"commands sent, [1-9]\d* send errors, lost 1 time\(s\), 1 reconnects", out), out


def test_run_help_documents_the_exit_codes(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "exit status:" in text
    assert re.search(r"^  3 +with --link: commands were lost", text, re.M), text
    assert re.search(r"^  2 +bad input", text, re.M)
    assert "--quiet" in text


# --- handsyn run: progress while it runs ----------------------------------------------------------------------------

@pytest.mark.parametrize("quiet", [False, True])
def test_run_prints_a_progress_line_while_it_runs_unless_quiet(quiet, capsys):
    """A paced clip of 40 frames (1.3 s) gives at least one progress line on stderr; --quiet none."""
    argv = ["run", "--source", str(media_path("human_hand_video.mp4")), "--robot", "mitra", "--mapping", "joint",
            "--realtime", "--max-frames", "40"] + (["--quiet"] if quiet else [])
    assert main(argv) == 0
    cap = capsys.readouterr()
    progress = [line for line in cap.err.splitlines() if PROGRESS.match(line)]
    if quiet:
        assert not progress, cap.err
    else:
        assert progress, cap.err
        assert re.match(r"frame \d+/40  ", progress[0])
    assert "40 frames" in cap.out


def test_progress_line_rewrites_one_line_on_a_terminal_and_says_events_above_it():
    from handsyn.runtime.stream import ProgressLine

    out = io.StringIO()
    p = ProgressLine(out, tty=True)
    p.show("frame 1/9")
    p.show("frame 2/9")
    p.say("link tcp://h:1 lost: x")
    p.show("frame 3/9")
    p.close()
    assert out.getvalue() == ("\rframe 1/9\x1b[K\rframe 2/9\x1b[K\r\x1b[Khandsyn: link tcp://h:1 lost: x\n"
                              "\rframe 3/9\x1b[K\n")
    plain = io.StringIO()
    p = ProgressLine(plain, tty=False)
    p.show("frame 1/9")
    p.say("event")
    p.close()
    assert plain.getvalue() == "frame 1/9\nhandsyn: event\n"


# --- handsyn run: a robot whose MJCF model is not found -------------------------------------------------------------

def test_run_allegro_render_without_models_is_one_error_saying_what_to_do(tmp_path, monkeypatch, capsys, caplog):
    monkeypatch.delenv("HANDSYN_ROBOT_MODELS", raising=False)
    out = tmp_path / "sbs.mp4"
    rc = main(["run", "--source", str(media_path("thumbs_up.jpg")), "--robot", "allegro", "--render", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("handsyn: error: robot 'allegro': --render needs its MJCF model "
                             "wonik_allegro/right_hand.xml ($HANDSYN_ROBOT_MODELS is not set)")
    assert ("Set HANDSYN_ROBOT_MODELS to the folder of the robot hand models, e.g. "
            "HANDSYN_ROBOT_MODELS=../shared/data/robot_hands") in err[0]
    assert not [r for r in caplog.records if r.levelname == "WARNING"]   # no "using the joint mapping" first
    assert not list(tmp_path.iterdir())


def test_run_allegro_without_models_warns_once_and_uses_the_joint_mapping(monkeypatch, capsys, caplog):
    monkeypatch.delenv("HANDSYN_ROBOT_MODELS", raising=False)
    rc = main(["run", "--source", str(media_path("thumbs_up.jpg")), "--robot", "allegro"])
    assert rc == 0
    cap = capsys.readouterr()
    warnings = [line for line in cap.err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "using the joint mapping. Set HANDSYN_ROBOT_MODELS" in warnings[0], cap.err
    assert not [r for r in caplog.records if r.levelname == "WARNING"]
    assert "robot allegro (joint mapping)" in cap.out


def test_run_allegro_finds_the_models_folder(monkeypatch, capsys, shared_data):
    monkeypatch.setenv("HANDSYN_ROBOT_MODELS", str(shared_data / "robot_hands"))
    assert main(["run", "--source", str(media_path("thumbs_up.jpg")), "--robot", "allegro"]) == 0
    assert "robot allegro (direction mapping)" in capsys.readouterr().out


# --- recognize: messages that name the right option and the right line ---------------------------------------------

def test_recognize_bad_hand_model_names_hand_model_not_model(tmp_path, capsys):
    rc = main(["recognize", str(media_path("thumbs_up.jpg")), "--hand-model", str(tmp_path / "nope.task")])
    assert rc == 2
    err = capsys.readouterr().err
    assert err.startswith("handsyn: error: hand landmarker model not found: ")
    assert "(from --hand-model)" in err and "pass --hand-model PATH" in err
    assert "--model" not in err.replace("--hand-model", "")     # --model is the gesture model of this command


def _line_of(path, number: int) -> str:
    return path.read_text().splitlines()[number - 1]


def test_a_nan_in_a_landmark_csv_names_the_1_based_data_row_and_its_file_line(tmp_path, capsys):
    """The message's row and line are where a person opening the file finds the bad cell."""
    import pandas as pd
    from conftest import FIXTURES

    df = pd.read_csv(FIXTURES / "hand_media_landmarks.csv")
    df["x7"] = df["x7"].astype(float)
    df.loc[3, "x7"] = float("nan")               # the 4th data row, line 5 (header on line 1)
    p = tmp_path / "nan.csv"
    df.to_csv(p, index=False)
    assert main(["recognize", str(p)]) == 2
    err = capsys.readouterr().err
    m = re.search(r"NaN or infinite value in column x7 at data row (\d+) \(line (\d+) of a CSV, its header line 1\)",
                  err)
    assert m, err
    row, line = int(m.group(1)), int(m.group(2))
    assert (row, line) == (4, 5)
    cells = _line_of(p, line).split(",")
    assert cells[list(df.columns).index("x7")] == ""      # that line holds the empty cell


def test_a_bad_value_in_a_headerless_kazuhito_file_names_its_line(tmp_path):
    """Kazuhito's keypoint.csv has no header: data row N is line N."""
    import numpy as np

    from handsyn.datasets import read_any_landmark_table
    from handsyn.errors import InputError

    rows = np.tile(np.r_[0, np.linspace(-0.5, 0.5, 42)], (6, 1))
    rows[4, 9] = 1e300                                        # 5th row, line 5: finite, not a coordinate
    p = tmp_path / "keypoint.csv"
    np.savetxt(p, rows, delimiter=",", fmt="%.6g")
    with pytest.raises(InputError, match=r"at data row 5 \(line 5 of the file, which has no header\) is not a "
                                         r"landmark coordinate"):
        read_any_landmark_table(p)
    assert "1e+300" in _line_of(p, 5)


# --- atomic writes: the temp files of killed writers -----------------------------------------------------------------

SRC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")

# Writes half of a CSV through atomic_path, prints the temp's path, then waits for a line on stdin and finishes.
# the writer runs with SIGTERM / SIGHUP at their default action, as in a terminal: a test runner started under
# nohup (SIGHUP ignored, inherited by its children) must not turn the SIGHUP case into a process that never dies
_HELD_WRITER = r'''
import signal, sys
for _sig in (signal.SIGTERM, signal.SIGHUP):
    signal.signal(_sig, signal.SIG_DFL)
from handsyn.atomic import atomic_path
with atomic_path(sys.argv[1]) as tmp:
    with open(tmp, "w") as f:
        for i in range(50_000):
            f.write(f"{i},{i * i}\n")
        f.flush()
        print(tmp, flush=True)
        sys.stdin.readline()
        for i in range(50_000, 60_000):
            f.write(f"{i},{i * i}\n")
'''


def _held_writer(out) -> tuple[subprocess.Popen, str]:
    """A real writer process stopped half-way through writing ``out``; returns it and its temp file's path."""
    p = subprocess.Popen([sys.executable, "-c", _HELD_WRITER, str(out)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONPATH=SRC))
    tmp = p.stdout.readline().strip()
    assert tmp and os.path.getsize(tmp) > 100_000, tmp
    return p, tmp


def _hidden_names(folder) -> list[str]:
    return sorted(q.name for q in folder.iterdir() if q.name.startswith("."))


def test_next_write_in_the_folder_removes_killed_writers_temps_and_keeps_a_live_writers(tmp_path):
    """Two writers are killed (SIGKILL) mid-write of two outputs, a third is alive mid-write of a third output; the
    next handsyn write into that folder, of yet another output in a fresh process, removes both dead writers'
    half-written temps and leaves the live writer's alone, which then completes its output."""
    live, live_tmp = _held_writer(tmp_path / "live.csv")
    try:
        writers = [_held_writer(tmp_path / name) for name in ("pred.csv", "model.json")]   # all three mid-write
        killed = []
        for p, tmp in writers:
            p.kill()
            p.wait(30)                           # reaped: its pid is free, as after a real crash
            assert p.returncode == -signal.SIGKILL
            killed.append(os.path.basename(tmp))
        assert _hidden_names(tmp_path) == sorted(killed + [os.path.basename(live_tmp)])
        subprocess.run([sys.executable, "-c", "import sys; from handsyn.atomic import atomic_write_text;"
                        " atomic_write_text(sys.argv[1], 'a,b\\n1,2\\n')", str(tmp_path / "other.csv")],
                       check=True, env=dict(os.environ, PYTHONPATH=SRC), timeout=60)
        assert _hidden_names(tmp_path) == [os.path.basename(live_tmp)]   # only the live writer's temp is left
        assert (tmp_path / "other.csv").read_text() == "a,b\n1,2\n"
        live.stdin.write("go\n")
        live.stdin.flush()
        assert live.wait(30) == 0
    finally:
        if live.poll() is None:
            live.kill()
            live.wait(10)
    assert _hidden_names(tmp_path) == []
    lines = (tmp_path / "live.csv").read_text().splitlines()
    assert len(lines) == 60_000 and lines[-1] == "59999,3599880001"
    assert sorted(q.name for q in tmp_path.iterdir()) == ["live.csv", "other.csv"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_writer_stopped_by_sigterm_or_sighup_removes_its_temp_and_still_dies_of_the_signal(tmp_path, sig):
    """``timeout``, a closed terminal or ``kill PID`` mid-write: no temp is left, no output, and the process ends
    as that signal's default action ends it (its exit status says so)."""
    p, tmp = _held_writer(tmp_path / "pred.csv")
    p.send_signal(sig)
    assert p.wait(30) == -sig
    assert not os.path.exists(tmp)
    assert list(tmp_path.iterdir()) == []


# --- the test extra's packages fail when missing, never skip --------------------------------------------------------

def test_no_test_skips_when_a_package_of_the_test_extra_is_missing():
    """cvxpy (the independent reference of the l1 solvers) and Ray are in the ``test`` extra: a test that
    ``importorskip``s them would silently vanish on a broken install instead of failing."""
    tests = os.path.dirname(os.path.abspath(__file__))
    found = []
    for name in sorted(os.listdir(tests)):
        if name.endswith(".py"):
            with open(os.path.join(tests, name), encoding="utf-8") as f:
                for number, line in enumerate(f, 1):
                    if re.search(r"importorskip\(\s*[\"'](cvxpy|ray)\b", line):
                        found.append(f"{name}:{number}: {line.strip()}")
    assert not found, found


# --- estimators take the tables' flat rows (n, 42) / (n, 63), as scikit-learn users pass them ------------------------

def _asl_flat():
    """ASL letters (3 real frames per letter): flat (n, 63) rows x0, y0, z0, ..., z20 as the table holds them."""
    import pandas as pd
    from conftest import FIXTURES

    from handsyn.datasets.landmark_table import coord_columns

    df = pd.read_csv(FIXTURES / "static" / "asl_letters_sample.csv")
    return df[coord_columns(3)].to_numpy(dtype=float), df["label"].to_numpy(dtype=str)


def test_static_classifier_takes_flat_63_and_42_rows_like_the_3d_arrays():
    import numpy as np
    from sklearn.model_selection import cross_val_score

    from handsyn.gestures import StaticGestureClassifier

    flat, y = _asl_flat()
    hands = flat.reshape(len(flat), 21, 3)
    ref = StaticGestureClassifier().fit(hands, y)
    est = StaticGestureClassifier().fit(flat, y)                      # (n, 63), the table's own rows
    assert est.dims_ == 3
    np.testing.assert_array_equal(est.predict_proba(flat), ref.predict_proba(hands))
    assert (est.predict(flat[:5]) == y[:5]).all()
    flat2 = hands[..., :2].reshape(len(flat), 42)                     # (n, 42): x0, y0, ..., x20, y20
    ref2 = StaticGestureClassifier().fit(hands[..., :2], y)
    np.testing.assert_array_equal(StaticGestureClassifier().fit(flat2, y).predict_proba(flat2),
                                  ref2.predict_proba(hands[..., :2]))
    assert StaticGestureClassifier().fit(flat, y).predict(flat[0]).tolist() == [y[0]]   # one flat row (63,)
    # what a scikit-learn user writes, on Kazuhito's keypoint.csv rows as shipped: label, then 42 flat values
    from conftest import FIXTURES

    rows = np.loadtxt(FIXTURES / "static" / "keypoint_sample.csv", delimiter=",")
    scores = cross_val_score(StaticGestureClassifier(), rows[:, 1:], rows[:, 0].astype(int).astype(str), cv=3)
    assert scores.shape == (3,) and scores.min() > 0.8, scores


def test_the_shipped_common_model_and_the_rules_take_flat_rows():
    import numpy as np
    import pandas as pd
    from conftest import FIXTURES

    from handsyn.datasets import landmarks_array
    from handsyn.datasets.landmark_table import coord_columns
    from handsyn.gestures import StaticRuleRecognizer, load_static_model

    df = pd.read_csv(FIXTURES / "hand_media_landmarks.csv")
    hands = landmarks_array(df)
    flat = df[coord_columns(3)].to_numpy(dtype=float)
    size = (df["image_width"].to_numpy(), df["image_height"].to_numpy())
    common = load_static_model("common")
    got = common.predict(flat, image_size=size)
    assert got.tolist() == common.predict(hands, image_size=size).tolist()
    assert got[df["source"].tolist().index("hand_media/thumbs_up.jpg")] == "thumb_up"
    flat2 = hands[..., :2].reshape(len(df), 42)
    np.testing.assert_array_equal(common.predict_proba(flat2, unknown_aspect="average"),
                                  common.predict_proba(hands[..., :2], unknown_aspect="average"))
    rules = StaticRuleRecognizer()
    assert rules.predict(flat, image_size=size).tolist() == rules.predict(hands, image_size=size).tolist()


@pytest.mark.parametrize("shape", [(5, 40), (5, 64), (5, 21, 4), (5, 20, 3), (63, 1), (7,), (3, 2, 21, 3)])
def test_other_landmark_shapes_are_one_clear_error_naming_the_shape(shape):
    import numpy as np

    from handsyn.errors import InputError
    from handsyn.gestures import StaticGestureClassifier, StaticRuleRecognizer, load_static_model

    flat, y = _asl_flat()
    fitted = StaticGestureClassifier().fit(flat, y)
    bad = np.zeros(shape)
    for call in (lambda: fitted.predict(bad), lambda: StaticGestureClassifier().fit(bad, ["a", "b"] * 3),
                 lambda: load_static_model("common").predict(bad), lambda: StaticRuleRecognizer().predict(bad)):
        with pytest.raises(InputError) as exc:
            call()
        msg = str(exc.value)
        assert f"got {shape}" in msg, msg
        assert "(n, 21, 2|3) or flat rows (n, 42|63)" in msg, msg


# --- HandState.from_landmarks says which coordinates it wants ---------------------------------------------------------

def test_hand_state_docstring_says_world_metres_or_pixels_and_the_claims_hold():
    """The docstring names the two right inputs (world metres, image landmarks in pixels via to_pixels) and warns
    against MediaPipe's normalised image coordinates; on real photos: the angles are unit-free (metres, millimetres
    and pixels at any scale agree), and normalised coordinates on a non-square photo distort them."""
    import numpy as np
    import pandas as pd
    from conftest import FIXTURES

    from handsyn.datasets import landmarks_array, world_landmarks_array
    from handsyn.hand import HandState, to_pixels

    doc = " ".join(HandState.from_landmarks.__doc__.split())
    for phrase in ("shape (21, 3)", "x, y and z in **one unit** (isotropic)", "**MediaPipe's world landmarks**",
                   "metres", "``wx0, wy0, wz0, ..., wz20``", "image landmarks **in pixels**",
                   "*normalised* (x / image width and y / image height, 0..1", ":func:`handsyn.hand.to_pixels`",
                   "on a non-square image x and y are in different units and every angle is distorted"):
        assert phrase in doc, phrase
    df = pd.read_csv(FIXTURES / "hand_media_landmarks.csv")
    w, h = df["image_width"].to_numpy(), df["image_height"].to_numpy()
    image, world = landmarks_array(df), world_landmarks_array(df)
    pixels = to_pixels(image, w, h)
    worst = 0.0
    for i in range(len(df)):
        ang = HandState.from_landmarks(pixels[i]).angles_deg
        np.testing.assert_allclose(HandState.from_landmarks(pixels[i] / 37.0).angles_deg, ang, atol=1e-9)
        np.testing.assert_allclose(HandState.from_landmarks(world[i] * 1000).angles_deg,
                                   HandState.from_landmarks(world[i]).angles_deg, atol=1e-9)
        if abs(w[i] / h[i] - 1) > 0.2:                     # a non-square photo
            worst = max(worst, np.abs(HandState.from_landmarks(image[i]).angles_deg - ang).max())
    assert worst > 5.0, worst                               # normalised coordinates: angles off by degrees


def test_no_hands_give_no_rows_and_non_numbers_are_one_clear_error():
    import numpy as np

    from handsyn.errors import InputError
    from handsyn.gestures import StaticGestureClassifier, StaticRuleRecognizer, load_static_model

    flat, y = _asl_flat()
    models = (StaticGestureClassifier().fit(flat, y), load_static_model("common"), StaticRuleRecognizer())
    for model in models:
        for empty in (np.zeros((0, 63)), np.zeros((0, 42)), np.zeros((0, 21, 3))):
            assert model.predict(empty).shape == (0,)                   # used to be scikit-learn's ValueError
        for bad, says in (([[1.0, 2.0], [3.0]], r"expected landmarks of shape .* as numbers"),
                          ([["a"] * 42], r"expected landmarks of shape .* as numbers"),
                          (np.zeros((2, 63), dtype=complex), "expected landmarks as real numbers, got complex")):
            with pytest.raises(InputError, match=says):
                model.predict(bad)
