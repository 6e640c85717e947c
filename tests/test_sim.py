"""MuJoCo simulation: position actuators follow commands, couplings hold, off-screen rendering works."""
from __future__ import annotations

import numpy as np
import pytest

from handsyn.robots import load_robot
from handsyn.sim import RobotSim
from handsyn.viz import compose_side_by_side


def test_mitra_tracks_targets_and_couples_pip_dip():
    with RobotSim("mitra") as sim:
        target = np.array([0.9, 1.2, 0.3, 0.8, 1.5])
        sim.set_target(target)
        sim.step(1.0)
        assert np.max(np.abs(sim.positions() - target)) < 0.02        # rad, after 1 s
        q = sim.data.qpos
        jid = {sim.model.joint(i).name: sim.model.jnt_qposadr[i] for i in range(sim.model.njnt)}
        assert q[jid["index_pip"]] == pytest.approx(q[jid["index_mcp"]], abs=0.02)
        assert q[jid["index_dip"]] == pytest.approx(0.7 * q[jid["index_mcp"]], abs=0.02)


def test_yaml_coupling_matches_mjcf_equalities():
    spec = load_robot("mitra")
    with RobotSim(spec) as sim:
        m = sim.model
        eqs = {(m.joint(m.eq_obj1id[i]).name, m.joint(m.eq_obj2id[i]).name): m.eq_data[i][1] for i in range(m.neq)}
    act_joint = {"thumb": "thumb_mcp", "index": "index_mcp", "middle": "middle_mcp", "ring": "ring_mcp",
                 "pinky": "pinky_mcp"}
    assert len(eqs) == len(spec.coupling)
    for c in spec.coupling:
        assert eqs[(c["joint"], act_joint[c["follows"]])] == pytest.approx(c["ratio"])


def test_render_png_and_side_by_side(tmp_path):
    import imageio.v3 as iio
    with RobotSim("sr_fingers") as sim:
        open_img = sim.render(160, 120)
        sim.set_target(np.array([0.5, 1.2, 1.0, -0.5, 1.2, 1.0]))
        sim.step(1.0)
        bent = sim.render(160, 120)
    assert open_img.shape == (120, 160, 3) and open_img.dtype == np.uint8
    assert open_img.std() > 5                                   # not a blank frame
    assert np.mean(np.abs(open_img.astype(int) - bent)) > 1     # the picture follows the robot
    iio.imwrite(tmp_path / "robot.png", bent)
    assert iio.imread(tmp_path / "robot.png").shape == (120, 160, 3)
    person = np.zeros((720, 1280, 3), np.uint8)
    out = compose_side_by_side(person, bent, height=240)
    assert out.shape[0] == 240 and out.shape[1] % 2 == 0 and out.shape[1] == 426 + 320


@pytest.mark.slow
def test_render_side_by_side_for_the_demo(tmp_path):
    from handsyn.demo import media_path
    from handsyn.runtime import render_side_by_side
    video = media_path("human_hand_video.mp4")
    out, png = tmp_path / "demo.mp4", tmp_path / "demo.png"
    rep = render_side_by_side(video, out, robot="mitra", max_frames=8, height=240, png_path=png)
    assert rep["out"] == str(out) and rep["frames"] == 8 and rep["frames_with_hand"] == 8
    import imageio.v3 as iio
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 8 and frames.shape[1] == 240
    still = iio.imread(png)
    assert still.shape == frames.shape[1:]
    # the still is one of the video's frames, in RGB (OpenCV writes it: a BGR mix-up would show here)
    diff = [np.abs(f.astype(float) - still).mean() for f in frames]
    swapped = [np.abs(f.astype(float) - still[..., ::-1]).mean() for f in frames]
    assert min(diff) < 3 and min(swapped) > 2 * min(diff) + 1, (min(diff), min(swapped))
