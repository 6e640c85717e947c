"""``handsyn synergies reconstruct`` writes joint angles (deg) by default, or the velocity profile; the angles
integrate back to the demonstration's own angles."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from handsyn.cli.main import main
from handsyn.datasets import landmarks_array, read_landmark_table
from handsyn.hand import PAPER_JOINTS, paper_joint_angles
from handsyn.synergies.inputs import read_profile_file

FIXTURES = Path(__file__).parent / "fixtures" / "synergies"


@pytest.fixture(scope="module")
def demo(tmp_path_factory) -> tuple[Path, Path, np.ndarray, np.ndarray]:
    """The open hand -> fist fixture as one movement, a model fitted on it, its angles (frames, 11) and times."""
    tmp = tmp_path_factory.mktemp("rec")
    df = read_landmark_table(FIXTURES / "asl_B_to_A.csv")
    df["label"] = "fist"
    table = tmp / "fist.csv"
    df.to_csv(table, index=False)
    model = tmp / "fist.hsyn"
    # one gesture and a tiny l: the bank spans the demonstration, so its reconstruction is near exact
    assert main(["synergies", "fit", "-o", str(model), "--landmarks", str(table), "--mode", "movement",
                 "--l1-penalty", "1e-9"]) == 0
    # image landmarks to pixels (x * width, y * height, z * width), so angles are not skewed by the 4:3 aspect
    w, h = df["image_width"].to_numpy(float), df["image_height"].to_numpy(float)
    lm = landmarks_array(df) * np.stack([w, h, w], axis=-1)[:, None, :]
    return table, model, paper_joint_angles(lm), df["timestamp_ms"].to_numpy(float)


def test_angles_integrate_back_to_the_demonstration(demo, tmp_path, capsys):
    table, model, angles, t = demo
    out = tmp_path / "angles.csv"
    assert main(["synergies", "reconstruct", str(model), str(table), "--mode", "movement", "-o", str(out)]) == 0
    assert "wrote joint angles (deg, 101 samples from the start posture)" in capsys.readouterr().out
    got = pd.read_csv(out, index_col="sample")
    assert list(got.columns) == [f"{j}_deg" for j in PAPER_JOINTS] and len(got) == 101
    # the demonstration's own angles at 101 evenly spaced instants from its first to its last frame
    grid = np.linspace(t[0], t[-1], 101)
    want = np.stack([np.interp(grid, t, angles[:, j]) for j in range(len(PAPER_JOINTS))], axis=1)
    np.testing.assert_allclose(got.iloc[0], angles[0], atol=1e-9)          # starts at the first frame
    np.testing.assert_allclose(got.to_numpy(), want, atol=0.05)             # and follows it, in degrees
    assert np.ptp(want, axis=0).max() > 60                                 # a real open -> fist movement


def test_velocity_output_is_the_derivative_of_the_angles(demo, tmp_path, capsys):
    table, model, angles, _ = demo
    a, v = tmp_path / "a.csv", tmp_path / "v.csv"
    for path, what in ((a, "angles"), (v, "velocity")):
        assert main(["synergies", "reconstruct", str(model), str(table), "--mode", "movement", "-o", str(path),
                     "--write", what]) == 0
    assert "wrote angular velocities (deg per sample, 100 samples)" in capsys.readouterr().out
    vel = pd.read_csv(v, index_col="sample")
    assert list(vel.columns) == [f"{j}_deg_per_sample" for j in PAPER_JOINTS] and len(vel) == 100
    np.testing.assert_allclose(np.diff(pd.read_csv(a, index_col="sample").to_numpy(), axis=0), vel.to_numpy(),
                               atol=1e-9)
    np.testing.assert_allclose(read_profile_file(v), vel.to_numpy().T)     # a velocity CSV reads back as INPUT


def test_an_angle_csv_is_not_mistaken_for_a_profile(demo, tmp_path, capsys):
    table, model, _, _ = demo
    a = tmp_path / "a.csv"
    assert main(["synergies", "reconstruct", str(model), str(table), "--mode", "movement", "-o", str(a)]) == 0
    capsys.readouterr()
    assert main(["synergies", "encode", str(model), str(a)]) == 2
    assert "holds joint angles (columns <joint>_deg), not a velocity profile" in capsys.readouterr().err
