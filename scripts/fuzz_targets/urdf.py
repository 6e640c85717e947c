"""Fuzz target for the URDF -> robot YAML + MJCF path (``handsyn robots add``, issue 22 §4):

* ``urdf-add``: a URDF mutated as text (the generic damage) or as XML (an attribute set to a bad value, an element
  deleted or duplicated, a joint retyped, a mesh renamed) through ``robots add``. Seeds: the Allegro URDF of
  ``../shared/data/robot_hands_urdf`` (its mesh paths made absolute, so a case found anywhere finds them) and a
  small box hand written here (three fingers, a mimic joint) that needs no data.
"""
from __future__ import annotations

import os
import random
import re
from pathlib import Path
from typing import Any

BAD_VALUES = ("nan", "inf", "-inf", "", " ", "x", "1e400", "-1", "0", "1 2", "1 2 3 4", "9" * 400, "0 0 0",
              "package://nope/x.stl", "/nonexistent.stl", "x.glb", "floating", "planar", "fixed", "continuous",
              "\u0661", "1e-300", "-1e308")

BOX_HAND = """<?xml version="1.0"?>
<robot name="box_hand">
  <link name="palm"><visual><geometry><box size="0.08 0.02 0.09"/></geometry></visual></link>
  {fingers}
</robot>
"""
_LINK = ('<link name="{n}"><inertial><mass value="0.01"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" '
         'ixz="0" iyz="0"/></inertial><visual><origin xyz="0 0 0.015"/><geometry><box size="0.015 0.015 0.03"/>'
         '</geometry></visual></link>')
_JOINT = ('<joint name="{n}" type="revolute"><parent link="{p}"/><child link="{c}"/><origin xyz="{x}" rpy="0 0 0"/>'
          '<axis xyz="1 0 0"/><limit lower="-0.1" upper="1.5" effort="1" velocity="2"/>{mimic}</joint>')


def _box_hand() -> str:
    parts = []
    for f, x in (("thumb", -0.045), ("index", -0.025), ("middle", 0.0), ("ring", 0.025)):
        prev = "palm"
        for k in range(3):
            link = f"{f}_{k}"
            mimic = f'<mimic joint="{f}_j1" multiplier="0.8"/>' if (f == "index" and k == 2) else ""
            off = f"{x} 0 {0.045 if k == 0 else 0.03}"
            parts += [_LINK.format(n=link), _JOINT.format(n=f"{f}_j{k}", p=prev, c=link, x=off, mimic=mimic)]
            prev = link
    return BOX_HAND.format(fingers="\n  ".join(parts))


def _xml_mutate(harness: Any, rng: random.Random, data: bytes) -> tuple[str, bytes]:
    text = data.decode("utf-8", "replace")
    r = rng.random()
    if r < 0.45:
        attrs = list(re.finditer(r'(\w+)="([^"]*)"', text))
        if attrs:
            a = rng.choice(attrs)
            v = rng.choice(BAD_VALUES)
            return f"attr-{a.group(1)}", (text[:a.start(2)] + v + text[a.end(2):]).encode()
    if r < 0.65:
        els = list(re.finditer(r"<(link|joint|visual|collision|inertial|limit|origin|axis|mimic|geometry|mesh|"
                               r"parent|child)\b[^>]*?(/>|>.*?</\1>)", text, re.S))
        if els:
            e = rng.choice(els)
            if rng.random() < 0.5:
                return f"delete-{e.group(1)}", (text[:e.start()] + text[e.end():]).encode()
            return f"duplicate-{e.group(1)}", (text[:e.end()] + e.group(0) + text[e.end():]).encode()
    if r < 0.75:
        return "retag", re.sub(r"<robot\b", rng.choice(("<robo", "<mujoco", "<robot><robot")), text, count=1).encode()
    return harness.text_mutate(rng, data)


def targets(harness: Any, work: Path) -> list:
    seeds = work / "urdf"
    seeds.mkdir(parents=True, exist_ok=True)
    box = seeds / "box_hand.urdf"
    if not box.exists():
        box.write_text(_box_hand(), encoding="utf-8")
    out = [str(box)]
    allegro = harness.SHARED / "robot_hands_urdf" / "allegro_hand" / "allegro_hand_right.urdf"
    seed = seeds / "allegro_right.urdf"
    if allegro.is_file():
        if not seed.exists():
            base = allegro.parent.resolve()
            text = re.sub(r'filename="(meshes/[^"]+)"', lambda m: f'filename="{base / m.group(1)}"',
                          allegro.read_text(encoding="utf-8"))
            seed.write_text(text, encoding="utf-8")
        out.append(str(seed))
    dest = work / f"urdf-out-{os.getpid()}"

    def argv(p: Path, s: Path) -> list[str]:
        return ["robots", "add", str(p), "--out", str(dest), "--name", "fuzz", "--force"]

    return [harness.Target("urdf-add", out, argv,
                           mutate=lambda rng, data, path: _xml_mutate(harness, rng, data), suffix=".urdf")]
