"""The ``sim:`` block of a robot description: physics settings applied to the loaded MuJoCo model.

The MJCFs (MuJoCo Menagerie's among them) are not ours: :class:`handsyn.sim.RobotSim` adjusts the model it loads
(see :func:`handsyn.sim.physics.load_sim_model`), never the file. This module only parses and checks the block; the
body names are checked against the model when it is loaded.

Keys (all optional)::

    sim:
      gravity_compensation: true          # every body's weight carried (as a real hand's controller does)
      actuators:                          # per command joint, or "*" for all (a joint's own entry wins key by key)
        "*": {kp: 3.0, kv: 0.05, forcerange: [-3, 3]}   # N m/rad, N m s/rad, N m (null: unlimited)
      exclude_contacts:                   # body pairs whose collision shapes overlap where the real parts do not
        - [rh_palm, rh_ffproximal]
      timestep: 0.002                     # s
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from handsyn.errors import InputError, excerpt, finite_float

__all__ = ["parse_sim_block", "SIM_KEYS", "ACTUATOR_KEYS"]

SIM_KEYS = ("gravity_compensation", "actuators", "exclude_contacts", "timestep")
ACTUATOR_KEYS = ("kp", "kv", "forcerange")


def _actuator(entry: Any, where: str) -> dict[str, Any]:
    if not isinstance(entry, dict):
        raise InputError(f"{where} must be a mapping of {', '.join(ACTUATOR_KEYS)}, got {excerpt(entry)}")
    bad = [str(k) for k in entry if k not in ACTUATOR_KEYS]
    if bad:
        raise InputError(f"{where}: unknown key {excerpt(bad[0])}; known: {', '.join(ACTUATOR_KEYS)}")
    out: dict[str, Any] = {}
    for key in ("kp", "kv"):
        if key in entry:
            v = finite_float(entry[key])
            if v is None or v < 0 or (key == "kp" and v == 0):
                limit = "> 0" if key == "kp" else ">= 0"
                raise InputError(f"{where}.{key} must be a finite number {limit}, got {excerpt(entry[key])}")
            out[key] = v
    if "forcerange" in entry:
        fr = entry["forcerange"]
        if fr is None:
            out["forcerange"] = None
        else:
            pair = [finite_float(v) for v in fr] if isinstance(fr, list) and len(fr) == 2 else [None]
            if None in pair or not pair[0] < 0 < pair[1]:
                raise InputError(f"{where}.forcerange must be [lower < 0, upper > 0] in N m (or null for "
                                 f"unlimited), got {excerpt(fr)}")
            out["forcerange"] = pair
    return out


def parse_sim_block(raw: Any, joints: tuple[str, ...], path: Path | str) -> dict[str, Any]:
    """Check a robot's ``sim:`` block; returns it normalised (``actuators`` expanded to one entry per joint).

    Parameters
    ----------
    raw : Any
        The YAML value (None or absent: no adjustments).
    joints : tuple of str
        The robot's command joints (n_joints,).
    path : path
        The YAML file, for the messages.

    Returns
    -------
    dict
        ``gravity_compensation`` (bool), ``actuators`` ({joint: {kp, kv, forcerange}}, only the joints set),
        ``exclude_contacts`` (list of [body, body]), ``timestep`` (s, or absent).

    Raises
    ------
    InputError
        A key that is not known, a value that is not finite / of the wrong kind, or an unknown joint; the message
        names the file and the key.
    """
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise InputError(f"{path}: 'sim' must be a mapping of {', '.join(SIM_KEYS)} (see docs/robots.md)")
    bad = [str(k) for k in raw if k not in SIM_KEYS]
    if bad:
        raise InputError(f"{path}: sim: unknown key {excerpt(bad[0])}; known: {', '.join(SIM_KEYS)}")
    out: dict[str, Any] = {}
    if "gravity_compensation" in raw:
        if not isinstance(raw["gravity_compensation"], bool):
            raise InputError(f"{path}: sim.gravity_compensation must be true or false, "
                             f"got {excerpt(raw['gravity_compensation'])}")
        out["gravity_compensation"] = raw["gravity_compensation"]
    if "actuators" in raw:
        table = raw["actuators"]
        if not isinstance(table, dict):
            raise InputError(f"{path}: sim.actuators must map command joints (or \"*\") to {{kp, kv, forcerange}}")
        unknown = [str(j) for j in table if j != "*" and j not in joints]
        if unknown:
            raise InputError(f"{path}: sim.actuators: unknown joint {excerpt(unknown[0])}; "
                             f"joints: {', '.join(joints)}")
        base = _actuator(table["*"], f"{path}: sim.actuators.*") if "*" in table else {}
        acts = {}
        for j in joints:
            entry = {**base, **(_actuator(table[j], f"{path}: sim.actuators.{j}") if j in table else {})}
            if entry:
                acts[j] = entry
        out["actuators"] = acts
    if "exclude_contacts" in raw:
        pairs = raw["exclude_contacts"]
        if not isinstance(pairs, list):
            raise InputError(f"{path}: sim.exclude_contacts must be a list of [body, body] pairs")
        for i, p in enumerate(pairs):
            if not (isinstance(p, list) and len(p) == 2 and all(isinstance(b, str) and b for b in p)
                    and p[0] != p[1]):
                raise InputError(f"{path}: sim.exclude_contacts[{i}] must be two different body names, "
                                 f"got {excerpt(p)}")
        out["exclude_contacts"] = [list(p) for p in pairs]
    if "timestep" in raw:
        ts = finite_float(raw["timestep"])
        if ts is None or not 1e-5 <= ts <= 0.01:
            raise InputError(f"{path}: sim.timestep must be a number of seconds in [1e-05, 0.01], "
                             f"got {excerpt(raw['timestep'])}")
        out["timestep"] = ts
    return out
