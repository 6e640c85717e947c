"""``handsyn robots add hand.urdf`` on the Allegro URDF (dex-urdf) against its MJCF twin (Menagerie's wonik_allegro).

The joint correspondence is written out here (URDF ``joint_{4f+i}.0`` is finger f's i-th joint, fingers in the
URDF's order index, middle, ring, thumb on the right hand and ring, middle, index, thumb on the left (its
``joint_0.0`` sits where Menagerie's left ``rf_base`` does); Menagerie names them ``{ff,mf,rf,th}j{i}``), not taken
from the code under test. Positions are compared after a rigid fit of the base frames on the zero posture (the two
models place the palm differently in the world); the other postures are then checked with that same transform.
"""
from __future__ import annotations

import json
import os

import mujoco
import numpy as np
import pytest

from conftest import FIXTURES, one_error_line, shared_path
from handsyn.cli.main import main
from handsyn.errors import InputError
from handsyn.robots import RobotKinematics, load_robot
from handsyn.robots.urdf_robot import add_urdf_robot

FINGERS = ("ff", "mf", "rf", "th")
URDF_TO_MJCF = {f"joint_{4 * f + i}.0": f"{p}j{i}" for f, p in enumerate(FINGERS) for i in range(4)}
URDF_TO_MJCF_LEFT = {f"joint_{4 * f + i}.0": f"{p}j{i}" for f, p in enumerate(("rf", "mf", "ff", "th"))
                     for i in range(4)}
DIGIT_OF = {"ff": "index", "mf": "middle", "rf": "ring", "th": "thumb"}


def _urdf(side: str = "right"):
    return shared_path("robot_hands_urdf", "allegro_hand", f"allegro_hand_{side}.urdf")


@pytest.fixture(scope="module")
def added(tmp_path_factory):
    out = tmp_path_factory.mktemp("robots")
    return add_urdf_robot(_urdf(), out_dir=out)


def _rigid_fit(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, t minimising |R a + t - b| (Kabsch), a and b (n, 3)."""
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    s = np.diag([1, 1, np.sign(np.linalg.det(vt.T @ u.T))])
    r = vt.T @ s @ u.T
    return r, cb - r @ ca


def _points(model, qpos_by_joint: dict[str, float], tips: dict[str, tuple[int, np.ndarray]], names: list[str]):
    """Joint anchors (in ``names`` order) then fingertip points (FINGERS order), world, m."""
    d = mujoco.MjData(model)
    for jn, v in qpos_by_joint.items():
        d.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jn)]] = v
    mujoco.mj_kinematics(model, d)
    anchors = [d.xanchor[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, jn)] for jn in names]
    tip = [d.xpos[b] + d.xmat[b].reshape(3, 3) @ p for b, p in (tips[f] for f in FINGERS)]
    return np.array([*anchors, *tip])


def _menagerie_tips(model) -> dict[str, tuple[int, np.ndarray]]:
    """Menagerie's fingertip: the far end (along the distal link's z, the finger's axis) of its tip mesh."""
    out = {}
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    for f in FINGERS:
        distal = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{f}_distal")
        tipb = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{f}_tip")
        g = [i for i in range(model.ngeom) if model.geom_bodyid[i] == tipb
             and model.geom_type[i] == mujoco.mjtGeom.mjGEOM_MESH][0]
        m = model.geom_dataid[g]
        v = model.mesh_vert[model.mesh_vertadr[m]:model.mesh_vertadr[m] + model.mesh_vertnum[m]]
        w = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
        R, x = d.xmat[distal].reshape(3, 3), d.xpos[distal]
        local = (w - x) @ R
        out[f] = (distal, np.array([0.0, 0.0, local[:, 2].max()]))
    return out


def _postures(lower: np.ndarray, upper: np.ndarray) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(22)
    out = {"zero": np.clip(0.0, lower, upper), "mid-range": (lower + upper) / 2}
    for k in range(3):
        out[f"random {k + 1}"] = rng.uniform(lower, upper)
    return out


THUMB_POINTS = [12, 13, 14, 15, 19]   # the thumb's joint anchors and tip in _points' order


def compare(urdf_side: str, mjcf_side: str, out_dir, fit_thumb: bool = True) -> dict:
    """Joint-limit and fingertip / joint-position differences of the added URDF robot vs the Menagerie MJCF; the
    base frames aligned by a rigid fit of the zero posture's points (without the thumb's: ``fit_thumb=False``)."""
    added = add_urdf_robot(_urdf(urdf_side), out_dir=out_dir, force=True)
    spec = added.spec
    um = mujoco.MjModel.from_xml_path(str(added.mjcf))
    mm = mujoco.MjModel.from_xml_path(str(shared_path("robot_hands", "wonik_allegro", f"{mjcf_side}_hand.xml")))
    table = URDF_TO_MJCF_LEFT if urdf_side == "left" else URDF_TO_MJCF
    names_u = list(table)
    names_m = [table[n] for n in names_u]
    lo_u = np.array([spec.lower[spec.index(n)] for n in names_u])
    hi_u = np.array([spec.upper[spec.index(n)] for n in names_u])
    rng_m = np.array([mm.jnt_range[mujoco.mj_name2id(mm, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in names_m])
    limit_diff = float(np.max(np.abs(np.c_[lo_u, hi_u] - rng_m)))
    by_digit = {f.digit: f for f in added.guess.fingers}
    tips_u = {f: (mujoco.mj_name2id(um, mujoco.mjtObj.mjOBJ_BODY, by_digit[DIGIT_OF[f]].distal),
                  by_digit[DIGIT_OF[f]].tip) for f in FINGERS}
    tips_m = _menagerie_tips(mm)
    post = _postures(lo_u, hi_u)
    pu = {k: _points(um, dict(zip(names_u, q)), tips_u, names_u) for k, q in post.items()}
    pm = {k: _points(mm, dict(zip(names_m, q)), tips_m, names_m) for k, q in post.items()}
    fit = [i for i in range(20) if fit_thumb or i not in THUMB_POINTS]
    R, t = _rigid_fit(pu["zero"][fit], pm["zero"][fit])
    rows = {}
    for k in post:
        err = np.linalg.norm(pu[k] @ R.T + t - pm[k], axis=1) * 1000
        rows[k] = {"tips_max_mm": float(err[16:].max()), "tips_median_mm": float(np.median(err[16:])),
                   "joints_max_mm": float(err[:16].max()),
                   "fingers_max_mm": float(np.delete(err, THUMB_POINTS).max()),
                   "thumb_max_mm": float(err[THUMB_POINTS].max())}
    return {"limit_diff_rad": limit_diff, "postures": rows, "added": added}


def test_allegro_urdf_matches_its_mjcf_twin(tmp_path):
    res = compare("right", "right", tmp_path)
    added = res["added"]
    # same joints: 16, every URDF joint a command joint, in chains as the twin's
    assert set(added.spec.joints) == set(URDF_TO_MJCF)
    for f in added.guess.fingers:
        assert {URDF_TO_MJCF[j][:2] for j in f.joints} == {next(p for p, d in DIGIT_OF.items() if d == f.digit)}
    assert [URDF_TO_MJCF[j][-1] for f in added.guess.fingers for j in f.joints] == list("0123") * 4
    assert res["limit_diff_rad"] < 1e-3
    for k, row in res["postures"].items():
        assert row["tips_max_mm"] < 1.0, (k, row)
        assert row["joints_max_mm"] < 1.0, (k, row)
    # and the shipped Allegro's limits (its YAML) are the same
    shipped = load_robot("allegro")
    for jn, mj in URDF_TO_MJCF.items():
        i, k = added.spec.index(jn), shipped.index(mj.replace("j", "a"))
        assert abs(added.spec.lower[i] - shipped.lower[k]) < 1e-3 and abs(added.spec.upper[i] - shipped.upper[k]) < 1e-3


def test_handedness_guess_and_which_twin_matches(tmp_path):
    """The right URDF is Menagerie's right hand (previous test). The left pair differ in the thumb: dex-urdf puts the
    thumb's second joint at y = +5 mm in its parent link, Menagerie's left hand at -5 mm (its right hand, and both
    URDFs, at +5 mm), so the left thumb is 10 mm apart at every posture; the fingers match exactly."""
    right = compare("right", "right", tmp_path / "r")
    left = compare("left", "left", tmp_path / "l", fit_thumb=False)
    crossed = compare("right", "left", tmp_path / "x")
    assert right["added"].spec.handedness == "right" and left["added"].spec.handedness == "left"
    for row in left["postures"].values():
        assert row["fingers_max_mm"] < 1.0, row
        assert 9.0 < row["thumb_max_mm"] < 11.0, row
    for f in left["added"].guess.fingers:     # by position: the left URDF's index is joint_8..11
        assert {URDF_TO_MJCF_LEFT[j][:2] for j in f.joints} == {next(p for p, d in DIGIT_OF.items() if d == f.digit)}
    # the right URDF is not the left MJCF: no rigid motion maps one onto the other
    assert crossed["postures"]["zero"]["tips_max_mm"] > 10.0


def test_written_pair_is_a_robot_like_the_shipped_ones(added):
    spec = load_robot(added.yaml)
    assert spec.handedness == "right" and spec.mjcf == {"path": added.mjcf.name}
    assert spec.within_limits(spec.safe) and spec.safe[spec.index("joint_12.0")] == pytest.approx(0.263)
    assert np.allclose(spec.velocity, 3.14)                 # the URDF's <limit velocity>
    text = added.yaml.read_text()
    assert "GUESS" in text and "index_mcp" in text
    jm = spec.joint_map["joints"]
    assert jm["joint_1.0"] == {"index_mcp": 1.0} and jm["joint_0.0"]["sources"] == {"abd_index_middle": 1.0}
    m = mujoco.MjModel.from_xml_path(str(added.mjcf))
    assert m.nu == 16 and not np.any(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)   # fixed base, one servo each
    assert {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(m.nsite)} == \
        {"thumb_tip", "index_tip", "middle_tip", "ring_tip"}
    # meshes are found relative to the MJCF (the pair moves with the URDF's folder)
    # (judged on resolved paths, as robots add does: shared data reached through a symlink resolves elsewhere)
    assert 'file="/' not in added.mjcf.read_text() or \
        os.path.commonpath([added.mjcf.resolve(), _urdf().resolve()]) == "/"


def test_recorded_landmarks_give_commands_inside_the_limits(added):
    from handsyn.runtime.pipeline import FramePipeline

    rec = np.load(FIXTURES / "human_hand_video_landmarks.npz")
    spec = load_robot(added.yaml)
    size = tuple(int(v) for v in rec["image_size"])
    for mapping in ("joint", "direction"):
        pipe = FramePipeline(str(added.yaml), mapping)
        cmds = np.array([pipe.process(rec["world"][i].astype(float), rec["image"][i].astype(float), 1 / 30,
                                      handedness=str(rec["handedness"][i]), image_size=size).command
                         for i in range(0, 621, 3)])
        assert all(spec.within_limits(c) for c in cmds)
        assert np.ptp(cmds, axis=0).max() > 0.3, mapping   # the hand moves: the commands follow the person


def test_run_with_urdf_records_commands_inside_the_limits(tmp_path, capsys):
    from handsyn.demo import media_path
    from handsyn.link import read_joint_states

    urdf = _urdf()
    mcap = tmp_path / "run.mcap"
    rc = main(["run", "--source", str(media_path("human_hand_video.mp4")), "--urdf", str(urdf),
               "--max-frames", "6", "--record", str(mcap), "--json", "-q"])
    assert rc == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["robot"] == "allegro_right" and rep["frames_with_hand"] == 6
    msgs = read_joint_states(mcap)
    assert len(msgs) == 6
    spec = add_urdf_robot(urdf, out_dir=tmp_path / "r").spec
    for msg in msgs:
        q = np.array([msg["position"][msg["name"].index(j)] for j in spec.joints])
        assert spec.within_limits(q)


def test_cli_add_refuses_to_overwrite_and_names_broken_urdfs(tmp_path, capsys):
    urdf = _urdf()
    assert main(["robots", "add", str(urdf), "--out", str(tmp_path), "--name", "myhand"]) == 0
    assert "wrote" in capsys.readouterr().out
    before = (tmp_path / "myhand.yaml").read_text()
    assert main(["robots", "add", str(urdf), "--out", str(tmp_path), "--name", "myhand"]) == 2
    assert "already exist; pass --force" in one_error_line(capsys)
    assert main(["robots", "add", str(urdf), "--out", str(tmp_path), "--name", "myhand", "--force"]) == 0
    assert (tmp_path / "myhand.yaml").read_text() == before
    assert main(["robots", "add", str(urdf), "--out", str(tmp_path), "--name", "allegro"]) == 2
    assert "shipped robot" in one_error_line(capsys)
    glb = urdf.with_name("allegro_hand_right_glb.urdf")
    assert main(["robots", "add", str(glb), "--out", str(tmp_path)]) == 2
    err = one_error_line(capsys)
    assert str(glb) in err and "base_link" in err and ".glb" in err
    assert main(["robots", "add", str(tmp_path / "nope.urdf")]) == 2
    assert "nope.urdf does not exist" in one_error_line(capsys)


LINK = '<link name="{n}"><inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ' \
       'ixz="0" iyz="0"/></inertial><visual><geometry><box size="0.01 0.01 0.03"/></geometry></visual></link>'
JOINT = '<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin xyz="{x}"/>' \
        '<axis xyz="0 1 0"/><limit lower="-0.1" upper="1.5" effort="1" velocity="2"/></joint>'


def _robot(links: list[str], joints: list[tuple[str, str, str, str]], extra: str = "") -> str:
    return ('<robot name="t">' + "".join(LINK.format(n=n) for n in links)
            + "".join(JOINT.format(n=n, p=p, c=c, x=x) for n, p, c, x in joints) + extra + "</robot>")


@pytest.mark.parametrize("text, message", [
    ("<robot", "not valid XML at line 1"),
    ("<mujoco/>", "a URDF's is <robot>"),
    (_robot(["a", "b"], []).replace("</robot>", '<joint name="f" type="fixed"><parent link="a"/><child link="b"/>'
                                                 "</joint></robot>"), "no movable joints"),
    (_robot(["a", "b", "c"], [("j1", "a", "b", "0 0 0.03"), ("j2", "b", "c", "0 0 0.03")]),
     "not a hand: the joints form a single chain"),
    (_robot(["a", "b"], [("j1", "a", "b", "0 0 nan")]), "joint 'j1' <origin xyz>: expected 3 finite numbers"),
    (_robot(["a", "b"], [("j1", "a", "zz", "0 0 0")]), "joint 'j1': <child link='zz'> names no link"),
    ('<robot name="t"><link name="a"><visual><geometry><mesh filename="meshes/none.stl"/></geometry></visual>'
     '</link></robot>', "link 'a' <visual>: mesh 'meshes/none.stl' not found"),
    (_robot(["a", "b"], [("j1", "a", "b", "0 0 0")]).replace('lower="-0.1"', 'lower="2"'),
     "joint 'j1' <limit>: lower '2' must be below upper '1.5'"),
    ('<!DOCTYPE r [<!ENTITY x "y">]><robot name="t"/>', "DOCTYPE / ENTITY"),
])
def test_broken_urdf_is_one_input_error_naming_file_element_value(tmp_path, text, message):
    p = tmp_path / "hand.urdf"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        add_urdf_robot(p, out_dir=tmp_path / "out")
    assert str(p) in str(exc.value) and message in str(exc.value)
    assert not (tmp_path / "out").exists()          # nothing written


def test_a_small_two_finger_urdf_hand_with_a_mimic_joint(tmp_path):
    links = ["palm", "th1", "th2", "ix1", "ix2"]
    joints = [("thumb_j1", "palm", "th1", "0.02 0 0.0"), ("thumb_j2", "th1", "th2", "0 0 0.03"),
              ("index_j1", "palm", "ix1", "0 0 0.05"), ("index_j2", "ix1", "ix2", "0 0 0.03")]
    text = _robot(links, joints).replace(
        '<joint name="index_j2"', '<joint name="index_j2"').replace(
        '<child link="ix2"/><origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="-0.1" upper="1.5" effort="1" '
        'velocity="2"/>', '<child link="ix2"/><origin xyz="0 0 0.03"/><axis xyz="0 1 0"/><limit lower="-0.1" '
        'upper="1.5" effort="1" velocity="2"/><mimic joint="index_j1" multiplier="0.8"/>')
    p = tmp_path / "two.urdf"
    p.write_text(text)
    added = add_urdf_robot(p, out_dir=tmp_path)
    spec = added.spec
    assert spec.joints == ("thumb_j1", "thumb_j2", "index_j1")        # the mimic joint follows, not commanded
    assert spec.coupling == ({"joint": "index_j2", "follows": "index_j1", "ratio": 0.8},)
    assert [f.digit for f in added.guess.fingers] == ["thumb", "index"] and added.guess.digits_by == "names"
    assert not spec.mimicry      # a palm frame needs three fingers: joint mapping only


if __name__ == "__main__":   # the comparison table: PYTHONPATH=src:tests python tests/test_robots_add_urdf.py
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        print("| URDF | MJCF twin | max joint-limit diff (rad) | posture | fingertips max / median (mm) | "
              "joint positions max (mm) | fingers' points max (mm) | thumb's points max (mm) |")
        print("|---|---|---|---|---|---|---|---|")
        for us, ms, ft in (("right", "right", True), ("left", "left", False), ("right", "left", True)):
            res = compare(us, ms, Path(tmp) / f"{us}-{ms}", fit_thumb=ft)
            for k, row in res["postures"].items():
                twin = f"wonik_allegro/{ms}_hand.xml{'' if ft else ' (fit without the thumb)'}"
                print(f"| allegro_hand_{us}.urdf | {twin} "
                      f"| {res['limit_diff_rad']:.1e} | {k} | {row['tips_max_mm']:.4f} / {row['tips_median_mm']:.4f} "
                      f"| {row['joints_max_mm']:.4f} | {row['fingers_max_mm']:.4f} | {row['thumb_max_mm']:.4f} |")


def test_simulated_added_hand_reaches_its_commands(added):
    """The written MJCF's servos track (a finger's first link is kept off the palm: MuJoCo does not filter contacts
    with a parent welded to the world), and its collision boxes are hidden behind the visual meshes (group 3)."""
    from handsyn.sim import RobotSim

    spec = load_robot(added.yaml)
    rng = np.random.default_rng(0)
    with RobotSim(spec) as sim:
        for cmd in [(spec.lower + spec.upper) / 2, *rng.uniform(spec.lower, spec.upper, (3, spec.n_joints)),
                    spec.safe]:
            sim.set_target(cmd)
            sim.step(0.5)
            assert np.abs(sim.positions() - cmd).max() < 0.05
        m = sim.model
        collide = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        assert np.all(m.geom_group[collide] == 3) and np.all(m.geom_group[~collide] == 2)


def test_spread_guess_spreads_the_flexed_finger_away_from_the_middle(added):
    """The Allegro's first finger joint turns about the straight finger's own axis: it spreads the finger only once
    it bends. A person's index spread (abd_index_middle above its 12 deg reference) must move the bent robot
    index away from the middle finger, the ring's (abd_middle_ring) the ring away."""
    spec = load_robot(added.yaml)
    m = mujoco.MjModel.from_xml_path(str(added.mjcf))
    d = mujoco.MjData(m)
    for spread, flex, mid_knuckle, tip in (("joint_0.0", "joint_1.0", "link_4.0", "index_tip"),
                                           ("joint_8.0", "joint_9.0", "link_4.0", "ring_tip")):
        gain = spec.joint_map["joints"][spread]["gain"]
        lateral = []
        for q in (0.0, 0.2 * np.sign(gain)):       # the person spreads 11.5 deg beyond the reference
            d.qpos[:] = 0
            d.qpos[m.jnt_qposadr[m.joint(flex).id]] = 1.0
            d.qpos[m.jnt_qposadr[m.joint(spread).id]] = q
            mujoco.mj_kinematics(m, d)
            lateral.append(abs(d.site_xpos[m.site(tip).id][1] - d.xpos[m.body(mid_knuckle).id][1]))
        assert lateral[1] > lateral[0] + 0.005, (spread, lateral)


def test_package_mesh_found_and_pair_moves_with_its_folder(tmp_path):
    """``package://PKG/...`` meshes are found under the URDF's folder; the MJCF names them relative to itself."""
    pkg = tmp_path / "my_hand_description"
    (pkg / "meshes").mkdir(parents=True)
    (pkg / "meshes" / "tip.obj").write_text("v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nv 0 0 0.02\n"
                                            "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n")
    links = ["palm", "th1", "th2", "ix1", "ix2", "md1", "md2"]
    joints = [("thumb_j1", "palm", "th1", "0.03 0 -0.03"), ("thumb_j2", "th1", "th2", "0 0 0.03"),
              ("index_j1", "palm", "ix1", "0.02 0 0.05"), ("index_j2", "ix1", "ix2", "0 0 0.03"),
              ("middle_j1", "palm", "md1", "0 0 0.05"), ("middle_j2", "md1", "md2", "0 0 0.03")]
    text = _robot(links, joints).replace(
        '<link name="ix2"><inertial>', '<link name="ix2"><visual><geometry><mesh filename="package://'
        'my_hand_description/meshes/tip.obj"/></geometry></visual><inertial>')
    (pkg / "urdf").mkdir()
    urdf = pkg / "urdf" / "hand.urdf"
    urdf.write_text(text)
    added = add_urdf_robot(urdf, out_dir=tmp_path / "robots")
    assert 'file="../my_hand_description/meshes/tip.obj"' in added.mjcf.read_text()
    new = tmp_path / "moved"                      # the robots folder and the meshes move together: still found
    new.mkdir()
    for d in ("robots", "my_hand_description"):
        (tmp_path / d).rename(new / d)
    kin = RobotKinematics(load_robot(new / "robots" / added.yaml.name))
    assert kin.model.nmesh == 1
