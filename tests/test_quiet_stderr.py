"""MediaPipe's native start-up lines (``W0000 ... inference_feedback_manager``) never reach the terminal, also
when the video is opened in one thread while the landmarker is built in another (``handsyn run``)."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import handsyn

MEDIA = Path(handsyn.__file__).parent / "data" / "media"
NATIVE = ("W0000", "inference_feedback_manager", "XNNPACK", "absl::InitializeLog")


def _python(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(Path(handsyn.__file__).parents[1])}
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], capture_output=True, text=True,
                          timeout=120, env=env)


def test_overlapping_windows_of_two_threads_stay_silent_and_restore_stderr():
    # thread A opens a window, B opens one inside it, A closes, B writes to fd 2, B closes, then fd 2 works again
    r = _python("""
        import os, threading
        from handsyn.capture.quiet import native_stderr_silenced
        a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
        def a():
            with native_stderr_silenced():
                a_in.set(); b_in.wait()
            a_out.set()
        def b():
            a_in.wait()
            with native_stderr_silenced():
                b_in.set(); a_out.wait()
                os.write(2, b"W0000 native line inside the second window\\n")
        threads = [threading.Thread(target=a), threading.Thread(target=b)]
        for t in threads: t.start()
        for t in threads: t.join()
        os.write(2, b"after both windows\\n")
    """)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "after both windows\n"


def test_mediapipe_logs_here_unless_silenced():
    # the control: this MediaPipe build does print its start-up lines to fd 2, so their absence below means something
    code = """
        import sys
        import numpy as np
        from PIL import Image
        from handsyn.capture import HandLandmarkDetector
        rgb = np.asarray(Image.open(sys.argv[1]).convert("RGB"))
        with HandLandmarkDetector(num_hands=1, mode="video", quiet=sys.argv[2] == "quiet") as det:
            det.detect(rgb, timestamp_ms=0.0)
        print("done", file=sys.stderr)
    """
    loud = _python(code, str(MEDIA / "victory.jpg"), "loud")
    assert loud.returncode == 0 and "inference_feedback_manager" in loud.stderr, loud.stderr
    quiet = _python(code, str(MEDIA / "victory.jpg"), "quiet")
    assert quiet.returncode == 0 and quiet.stderr == "done\n", quiet.stderr


def test_run_prints_no_native_lines():
    r = subprocess.run([sys.executable, "-m", "handsyn", "run", "--source", str(MEDIA / "human_hand_video.mp4"),
                        "--max-frames", "8"], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(Path(handsyn.__file__).parents[1])})
    assert r.returncode == 0, r.stderr
    assert "8 frames, 8 with a hand" in r.stdout
    assert not [line for line in r.stderr.splitlines() if any(k in line for k in NATIVE)], r.stderr
