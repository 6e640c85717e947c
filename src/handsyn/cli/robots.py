"""``handsyn robots list|show|serve``: the robot descriptions, and a robot server for the command link."""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

# lazy packages: only `robots serve` loads the server (and, with --sim, MuJoCo), only `robots add` the URDF reader
from handsyn import link, robots, sim
from handsyn.atomic import atomic_write_text
from handsyn.errors import HandsynError, InputError
from handsyn.extras import require_for
from handsyn.link.auth import check_bind

__all__ = ["register"]

TOKEN_ENV = "HANDSYN_LINK_TOKEN"


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    p = sub.add_parser("robots", help="list and inspect robot hands; serve one on the command link")
    rs = p.add_subparsers(dest="robots_cmd", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(sys.stderr), 2)[1])
    ls = rs.add_parser("list", help="robots handsyn knows (package and $HANDSYN_ROBOTS)")
    ls.set_defaults(func=_list)
    sh = rs.add_parser("show", help="joints, limits, postures and mappings of one robot")
    sh.add_argument("name", help="robot name (handsyn robots list) or a robot YAML file")
    sh.add_argument("--json", action="store_true", help="print the robot as JSON")
    sh.set_defaults(func=_show)
    ad = rs.add_parser("add", help="write a robot (YAML + MJCF) from a URDF hand, with a first mapping guess",
                       description="Read a URDF hand (MuJoCo's URDF reader; meshes relative to the file or "
                                   "package://), write NAME.yaml + NAME.xml: the URDF's joints, limits and velocity "
                                   "limits, a safe posture, position actuators, fingertip sites, and GUESSES (marked "
                                   "in the YAML) of handedness, digits and the joint map for you to edit. The pair is "
                                   "loaded back as a shipped hand before anything is written (docs/robots.md).")
    ad.add_argument("urdf", type=Path, help="the URDF file")
    ad.add_argument("--name", help="robot name (default: the URDF's robot name, lower case)")
    ad.add_argument("--out", type=Path, metavar="DIR",
                    help="folder for NAME.yaml and NAME.xml (default: the first $HANDSYN_ROBOTS folder, else .)")
    ad.add_argument("--force", action="store_true", help="replace existing files of that name")
    ad.set_defaults(func=_add)
    sv = rs.add_parser("serve", help="play the robot: a TCP command-link server (simulated or logging)",
                       description="Accept line-delimited JSON commands (docs/link-protocol.md). Binds 127.0.0.1 "
                                   "unless --host says otherwise; a non-loopback --host needs a token (or "
                                   "--insecure). Stops cleanly on Ctrl-C / SIGTERM.")
    sv.add_argument("name", help="robot name (handsyn robots list; an arm + hand robot too: every arm and hand "
                                 "joint) or a robot YAML file")
    sv.add_argument("--host", default="127.0.0.1",
                    help="bind address (default 127.0.0.1; 0.0.0.0 or a LAN address needs --token or --insecure)")
    sv.add_argument("--port", type=int, default=8765, help="TCP port (0: any free port)")
    sv.add_argument("--token", help=f"require this shared token (default ${TOKEN_ENV} if set)")
    sv.add_argument("--insecure", action="store_true",
                    help="allow a non-loopback --host without a token (anyone on the network can command the robot)")
    sv.add_argument("--stale-timeout", type=float, default=0.5, help="seconds without a command -> safe posture")
    sv.add_argument("--idle-timeout", type=float,
                    help="close connections silent for this many seconds (default: only those that never sent a "
                         "valid message, after 5 s)")
    sv.add_argument("--sim", action="store_true", help="apply commands to a MuJoCo simulation of the robot")
    sv.add_argument("--mjcf", help="the robot's MJCF (an arm + hand robot: the arm's; else found via "
                                   "$HANDSYN_ROBOT_MODELS)")
    sv.add_argument("--record", type=Path, metavar="OUT.mcap", help="record applied commands (ROS 2 JointState)")
    sv.add_argument("--log", type=Path, metavar="OUT.jsonl", help="without --sim: append commands to this file")
    sv.add_argument("--duration", type=float, help="stop after this many seconds")
    sv.add_argument("--port-file", type=Path, help="write the bound port here once listening")
    sv.set_defaults(func=_serve)


def _list(args: argparse.Namespace) -> int:
    from handsyn.robots.arm_hand_spec import DualArmHandSpec, list_arm_hands, load_arm_hand
    from handsyn.robots.spec import list_robots, load_robot
    for name in list_robots():
        spec = load_robot(name)
        print(f"{name:<12} {spec.n_joints:>3} joints  {spec.description}")
    arms = list_arm_hands()
    if arms:
        print("arm + hand robots (handsyn run --robot NAME: the whole arm follows; docs/arm.md):")
    for name in arms:
        a = load_arm_hand(name)
        hands = " + ".join(s.hand.name for s in a.sides.values()) if isinstance(a, DualArmHandSpec) else a.hand.name
        print(f"{name:<16} {len(a.robot.joints):>3} joints  arm {a.arm.name}, hand {hands}")
    return 0


def _add(args: argparse.Namespace) -> int:
    require_for("handsyn robots add", (None, "sim"))
    added = robots.add_urdf_robot(args.urdf, out_dir=args.out, name=args.name, force=args.force)
    spec, g = added.spec, added.guess
    print(f"wrote {added.yaml} and {added.mjcf}: robot {spec.name!r}, {spec.n_joints} joints, "
          f"{len(g.fingers)} digits ({', '.join(f.digit for f in g.fingers)}, by {g.digits_by}), "
          f"handedness {g.handedness or 'unknown'} (guess)")
    where = added.yaml.parent.resolve()
    on_path = any(Path(d).resolve() == where for d in os.environ.get("HANDSYN_ROBOTS", "").split(os.pathsep) if d)
    use = spec.name if on_path else str(added.yaml)
    print(f"check the GUESS lines of {added.yaml}, then: handsyn robots show {use}; "
          f"handsyn run --source VIDEO --robot {use} --render out.mp4"
          + ("" if on_path else f" (or export HANDSYN_ROBOTS={where} to use the name {spec.name})"))
    return 0


def _show(args: argparse.Namespace) -> int:
    from handsyn.robots.spec import load_robot
    spec = load_robot(args.name)
    d = spec.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
        return 0
    print(f"{spec.name}: {spec.description}")
    print(f"  description file: {spec.source}")
    print(f"  MJCF: {spec.mjcf}   mappings: {', '.join(d['mappings'])}")
    print(f"  {'joint':<12} {'lower':>8} {'upper':>8} {'vel rad/s':>9} {'neutral':>8} {'reference':>9} {'safe':>7}")
    for i, j in enumerate(spec.joints):
        print(f"  {j:<12} {spec.lower[i]:>8.3f} {spec.upper[i]:>8.3f} {spec.velocity[i]:>9.2f} "
              f"{spec.neutral[i]:>8.3f} {spec.reference[i]:>9.3f} {spec.safe[i]:>7.3f}")
    for c in spec.coupling:
        print(f"  coupling: {c['joint']} = {c['ratio']} x {c['follows']}")
    return 0


def _serve(args: argparse.Namespace) -> int:
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be 0-65535, got {args.port}")
    if not args.stale_timeout > 0:
        raise InputError(f"--stale-timeout must be > 0 s, got {args.stale_timeout}")
    if args.idle_timeout is not None and not args.idle_timeout > 0:
        raise InputError(f"--idle-timeout must be > 0 s, got {args.idle_timeout}")
    require_for("handsyn robots serve", *([("--sim", "sim")] if args.sim else []),
                *([("--record", "mcap")] if args.record else []))
    token = args.token or os.environ.get(TOKEN_ENV)
    with tempfile.TemporaryDirectory(prefix="handsyn-serve-") as tmp:
        spec, mjcf = _served_robot(args, Path(tmp))
        return _serve_robot(args, spec, mjcf, token)


def _served_robot(args: argparse.Namespace, tmp: Path) -> tuple[robots.RobotSpec, str | None]:
    """The robot to serve and its MJCF: a robot hand, or an arm + hand robot's composed robot (every arm and hand
    joint, one safety filter), its model written to ``tmp`` for ``--sim`` (``--mjcf``: the arm's MJCF, as in
    ``handsyn run``)."""
    from handsyn.robots.arm_hand_spec import is_arm_robot, load_arm_hand
    from handsyn.robots.spec import load_robot
    if not is_arm_robot(args.name):
        return load_robot(args.name), args.mjcf
    arm = load_arm_hand(args.name)
    check_bind(args.host, args.token or os.environ.get(TOKEN_ENV), args.insecure, arm.name)   # before composing
    if not args.sim:
        return arm.robot, None
    from handsyn.robots.arm_hand import composed_robot, write_composed
    model = write_composed(arm, tmp, args.mjcf)
    return composed_robot(arm, model), str(model)


def _serve_robot(args: argparse.Namespace, spec: robots.RobotSpec, mjcf: str | None, token: str | None) -> int:
    import asyncio  # here, not at the top: `robots list` / `show` need no event loop (asyncio is ~0.1 s to import)

    check_bind(args.host, token, args.insecure, spec.name)  # fail before a (slow) simulation starts; warns later
    backend: object
    if args.sim:
        backend = sim.SimBackend(sim.RobotSim(spec, mjcf=mjcf))
    else:
        backend = link.LogBackend(spec, log_path=args.log)
    recorder = link.JointStateRecorder(args.record, topic="/handsyn/joint_command", frame_id=spec.name) \
        if args.record else None
    server = link.CommandServer(spec, backend=backend, host=args.host, port=args.port,  # type: ignore[arg-type]
                           token=token, stale_timeout=args.stale_timeout, idle_timeout=args.idle_timeout,
                           insecure=args.insecure, recorder=recorder)

    listening = False

    async def main() -> None:
        nonlocal listening
        stop = asyncio.Event()
        for sig in (signal.SIGTERM, signal.SIGINT):  # finish the recording on a polite stop (systemd, Ctrl-C)
            with contextlib.suppress(NotImplementedError, RuntimeError):
                asyncio.get_running_loop().add_signal_handler(sig, stop.set)
        try:
            port = await server.start()
        except OSError as exc:
            raise HandsynError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
        listening = True
        if args.port_file:
            atomic_write_text(args.port_file, f"{port}\n")
        print(f"robot {spec.name} listening on tcp://{args.host}:{port}", flush=True)
        t0 = time.monotonic()
        try:
            while not stop.is_set() and (args.duration is None or time.monotonic() - t0 < args.duration):
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(stop.wait(), 0.1)
        finally:
            await server.stop()

    try:
        asyncio.run(main())
    except KeyboardInterrupt:
        pass
    finally:
        if recorder is not None:
            # a server that never listened leaves no recording; otherwise finish it, whatever stopped it
            if listening:
                recorder.close()
            else:
                recorder.abort()
    st = server.status()
    print(f"served {st['clients_total']} clients; counts {st['counts']}; stale events {st['stale_events']}",
          flush=True)
    return 0
