"""``handsyn arms handshake|assembly`` (the dual-arm QP in MuJoCo) and ``handsyn social`` (the social robot end to
end); ``handsyn say`` is in :mod:`handsyn.cli.say`."""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from typing import Any, Callable


from handsyn.atomic import atomic_write_text
from handsyn.errors import InputError, excerpt
from handsyn.extras import require_for
from handsyn.cli.options import IK_SOLVERS

__all__ = ["register", "EXIT_UNREACHED", "EXIT_TASKS_UNFINISHED", "parse_xyz", "parse_tasks"]

EXIT_UNREACHED = 3          # arms handshake: the hand did not reach the person's hand (best effort done)
EXIT_TASKS_UNFINISHED = 3   # arms assembly: a task was ended by a limit or Ctrl-C rather than carried out
TOKEN_ENV = "HANDSYN_LINK_TOKEN"
_MAX_TASKS = 1000           # --tasks: a sequence longer than this is a mistake, not an assembly
# argparse reads any word starting with "-" as an option unless it is one plain negative number: let the
# handshake parser take coordinate lists such as -1,0,1 or -.5,-2e-1,1 as values
_COORDS = re.compile(r"^-\.?\d[0-9.eE+\-]*(,[-+]?[0-9.eE+\-]*)*$")


def register(sub: argparse._SubParsersAction, groups: dict[str, argparse._SubParsersAction]) -> None:
    from handsyn.cli.body import reject_threshold_arg
    a = sub.add_parser("arms", help="dual-arm motions of the social robot (paper 004 section 5.3)")
    ars = a.add_subparsers(dest="arms_cmd", metavar="MOTION")
    a.set_defaults(func=lambda args: (a.print_help(sys.stderr), 2)[1])   # no MOTION: usage error
    h = ars.add_parser("handshake", help="reach a hand position, hold, shake, return (QP of Eqs. 18-20)",
                       description="Plan a handshake on the dual_iiwa robot with the velocity-level QP, every "
                                   "command through the safety filter; play it in MuJoCo and report the tracking "
                                   "error; optionally render it, record the commands as MCAP and send them on "
                                   "the command link.",
                       epilog=f"exit status: 0 the hand reached the person's hand; 2 bad input (one 'handsyn: "
                              f"error:' line); {EXIT_UNREACHED} the point is out of reach: the best effort within "
                              f"the joint limits was carried out and the summary (reached: false, closest "
                              f"approach) is still printed and written.")
    h._negative_number_matcher = _COORDS   # --to -1,0,1 is a value, not an option
    where = h.add_mutually_exclusive_group(required=True)
    where.add_argument("--to", help="the person's hand, x,y,z in metres (robot frame: x forward, "
                                    "y left, z up; e.g. 0.45,-0.2,1.05 or -0.1,0.3,1)")
    where.add_argument("--skeleton", help="follow the right hand of a recorded person instead (UTKinect "
                                          "joints_sSS_eEE.txt, MSRAction3D aAA_sSS_eEE_skeleton3D.txt or "
                                          "skeleton-npz): reach, hold and shake it as it moves, ask the person to "
                                          "come closer when it is out of reach; prints the distance to the hand "
                                          "while holding, the time to reach, beside the handshake to the hand's "
                                          "position at the start (the old behaviour)")
    h.add_argument("--at", type=float, help="with --skeleton: start the handshake at this time of the recording, s "
                                            "(default: the frame whose right hand is furthest out toward the robot)")
    h.add_argument("--distance", type=float, default=1.0,
                   help="with --skeleton: the person's shoulders this far in front of the robot's, m (default 1)")
    h.add_argument("--speech", help="with --skeleton: write the come-closer requests, spoken (espeak-ng) at their "
                                    "times from the start, as a WAV here")
    h.add_argument("--solver", choices=IK_SOLVERS, default="projection",
                   help="QP solver (default projection: Eq. 22 by Newton steps, compiled; daqp; network: Eq. 23)")
    h.add_argument("--render", help="write an MP4 of the MuJoCo replay")
    h.add_argument("--record", help="write the commands as MCAP (ROS 2 JointState)")
    h.add_argument("--link", help="also send every command to a robot server, tcp://HOST:PORT "
                                  "(e.g. handsyn robots serve dual_iiwa --sim)")
    h.add_argument("--json", help="write the summary (reach, tracking error) as JSON here")
    h.set_defaults(func=_handshake)
    asm = ars.add_parser("assembly", help="the thesis's pick-and-place assembly driven by task commands",
                         description="Carry out task commands (home, hover, next, open, previous, stop) on the "
                                     "assembly_arm cell in MuJoCo: --tasks runs a sequence (and renders it); "
                                     "--serve puts the cell behind the command link for handsyn command-loop. "
                                     "When the link stops (--duration, Ctrl-C) the tasks still queued are carried "
                                     "out in simulated time (at most --finish-limit s). The summary (stdout, and "
                                     "--json) lists every task received: done, interrupted / not run (a stop, "
                                     "home or joint command came) or unfinished, each with why.",
                           epilog=f"exit status: 0 every task was carried out or dropped by a stop / home as "
                                  f"asked; 2 bad input; {EXIT_TASKS_UNFINISHED} a task was unfinished (ended by "
                                  f"--finish-limit, the per-task limit of --tasks, or a second Ctrl-C); the "
                                  f"summary is still printed and written. A --host off loopback needs --token "
                                  f"(or ${TOKEN_ENV}) or --insecure.")
    asm.add_argument("--tasks", help="comma-separated task commands, e.g. next,next,previous,home")
    asm.add_argument("--serve", action="store_true", help="serve the cell on the command link instead")
    asm.add_argument("--host", default="127.0.0.1",
                     help="with --serve: bind address (default 127.0.0.1; off loopback needs --token or --insecure)")
    asm.add_argument("--port", type=int, default=8765, help="with --serve: TCP port (0: any free port)")
    asm.add_argument("--token", help=f"with --serve: require this shared token (default ${TOKEN_ENV} if set); "
                                     f"handsyn command-loop --token sends it")
    asm.add_argument("--insecure", action="store_true",
                     help="with --serve: allow a non-loopback --host without a token (anyone on the network can "
                          "command the cell)")
    asm.add_argument("--duration", type=float, help="serve for this many seconds (default: until Ctrl-C)")
    asm.add_argument("--finish-limit", type=float, default=120.0,
                     help="with --serve: after the link stops, carry out the queued tasks for at most this many "
                          "simulated seconds (default 120; 0: end them at once, reported unfinished)")
    asm.add_argument("--render", help="MP4 of the run (with --serve: written when the server stops)")
    asm.add_argument("--realtime", type=float, default=1.0, help="with --serve: simulated seconds per second")
    asm.add_argument("--json", help="write the summary (tasks and what became of each, placed parts, positions) "
                                    "as JSON here too")
    asm.set_defaults(func=_assembly)

    so = sub.add_parser("social", help="the social robot end to end: perception and behaviour over a message bus")
    ss = so.add_subparsers(dest="social_cmd", metavar="ACTION")
    so.set_defaults(func=lambda args: (so.print_help(sys.stderr), 2)[1])   # no ACTION: usage error
    r = ss.add_parser("run", help="recorded skeleton -> recognised gestures -> reactions: WAV, visemes, MCAP, video",
                      description="Start the perception process (replays the skeleton through a body gesture "
                                  "model, or with gestures from a labels file) and the behaviour process "
                                  "(reaction table -> speech, visemes, arm motion) over ZeroMQ on 127.0.0.1; "
                                  "stop both cleanly on Ctrl-C.")
    r.add_argument("--skeleton", required=True, help="one recording: UTKinect joints_sSS_eEE.txt, MSRAction3D "
                                                     "aAA_sSS_eEE_skeleton3D.txt or skeleton-npz")
    src = r.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", help="body gesture model (handsyn train body): recognises the gestures live")
    src.add_argument("--labels", help="CSV frame,gesture: gestures from a file instead of a model")
    r.add_argument("--reactions", help="reaction table YAML with its aliases (default: paper 004 Table 1, "
                                       "aliases for the UTKinect and MSRAction3D actions)")
    r.add_argument("--window", type=int, default=20, help="with --model: frames per decision (default 20)")
    r.add_argument("--hop", type=int, default=5, help="with --model: frames between decisions (default 5)")
    r.add_argument("--min-score", type=float, default=0.0,
                   help="with --model: a decision scoring below this is idle (0-1, default 0)")
    r.add_argument("--hold", type=int, default=1,
                   help="with --model: act only once this many consecutive decisions agree (default 1)")
    r.add_argument("--reject-threshold", type=reject_threshold_arg, default=None, metavar="X|off",
                   help="with --model: a decision whose novelty exceeds X is 'unknown', no gesture (default: the "
                        "threshold calibrated and stored in the model; off: never reject)")
    r.add_argument("-o", "--out", default="social_out")
    r.add_argument("--speed", type=float, default=1.0, help="replay speed (1 = real time)")
    r.add_argument("--distance", type=float, default=1.0, help="person's distance in front of the robot, m")
    r.add_argument("--no-render", action="store_true")
    r.set_defaults(func=lambda a: _require_social(a) or run_social(a.skeleton, a.labels, a.out, a.reactions, a.speed,
                                             not a.no_render, a.distance, model=a.model, window=a.window,
                                             hop=a.hop, min_score=a.min_score, hold=a.hold,
                                             reject_threshold=a.reject_threshold))
    # perceive / behave: the two processes social run starts; no help= keeps them out of the ACTION listing
    pe = ss.add_parser("perceive", description="(internal) the perception process of social run")
    pe.add_argument("--skeleton", required=True)
    pe.add_argument("--labels")
    pe.add_argument("--model")
    pe.add_argument("--window", type=int, default=20)
    pe.add_argument("--hop", type=int, default=5)
    pe.add_argument("--min-score", type=float, default=0.0)
    pe.add_argument("--hold", type=int, default=1)
    pe.add_argument("--reject-threshold", type=reject_threshold_arg, default=None)
    pe.add_argument("--connect", required=True)
    pe.add_argument("--speed", type=float, default=1.0)
    pe.add_argument("--distance", type=float, default=1.0)
    pe.add_argument("--peer-timeout", type=float, default=2.0)
    pe.set_defaults(func=lambda a: run_perception(a.skeleton, a.labels, a.connect, speed=a.speed,
                                                  distance=a.distance, peer_timeout=a.peer_timeout, model=a.model,
                                                  window=a.window, hop=a.hop, min_score=a.min_score,
                                                  hold=a.hold, token=env_token(),
                                                  reject_threshold=a.reject_threshold))
    be = ss.add_parser("behave", description="(internal) the behaviour process of social run")
    be.add_argument("-o", "--out", required=True)
    be.add_argument("--port-file", required=True)
    be.add_argument("--reactions")
    be.add_argument("--peer-timeout", type=float, default=1.0)
    be.add_argument("--no-render", action="store_true")
    be.set_defaults(func=lambda a: run_behaviour(a.out, a.port_file, a.reactions, a.peer_timeout,
                                                 render=not a.no_render, token=env_token()))



# what register()'s handlers call: the social stage (ZeroMQ, MuJoCo, scikit-learn) is imported when a command runs,
# not when its parser is built
def run_social(*args: Any, **kwargs: Any) -> int:
    from handsyn.social.run import run_social as run
    return run(*args, **kwargs)


def run_perception(*args: Any, **kwargs: Any) -> int:
    from handsyn.social.bus import run_perception as run
    return run(*args, **kwargs)


def run_behaviour(*args: Any, **kwargs: Any) -> int:
    from handsyn.social.bus import run_behaviour as run
    return run(*args, **kwargs)


def env_token() -> str | None:
    from handsyn.social.bus import env_token as token
    return token()

def _require_social(args: argparse.Namespace) -> None:
    """``social run`` starts the perception and behaviour processes: check their extras first, in this one."""
    require_for("handsyn social run", (None, "social"), *([] if args.no_render else [(None, "video")]))


def parse_tasks(text: str | None) -> list[str]:
    """``--tasks`` as a list of task names (checked: known names, at least one, at most 1,000)."""
    from handsyn.link import TASK_NAMES
    if not text:
        raise InputError("give --tasks (e.g. next,next,previous,home) or --serve")
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in names if t not in TASK_NAMES]
    if bad:
        raise InputError(f"unknown task {excerpt(bad[0], 42)} in --tasks; tasks: {', '.join(TASK_NAMES)}")
    if not names:
        raise InputError(f"--tasks {excerpt(text, 42)} names no task; tasks: {', '.join(TASK_NAMES)}")
    if len(names) > _MAX_TASKS:
        raise InputError(f"--tasks names {len(names)} tasks; at most {_MAX_TASKS}")
    return names


def _check_assembly_args(args: argparse.Namespace) -> str | None:
    """Numbers and the bind rule, before the (slow) MuJoCo cell is built; the token to require."""
    from handsyn.link.auth import check_bind
    for name, value, ok in (("--realtime", args.realtime, lambda v: 0 < v <= 100),
                            ("--duration", args.duration, lambda v: v is None or 0 <= v <= 1e7),
                            ("--finish-limit", args.finish_limit, lambda v: 0 <= v <= 1e5)):
        if value is not None and not (math.isfinite(value) and ok(value)):
            raise InputError(f"{name} out of range: {value}" + {"--realtime": " (0 < x <= 100)",
                                                                "--duration": " s (0-1e7)",
                                                                "--finish-limit": " s (0-1e5)"}[name])
    if not args.serve:
        return None
    if not 0 <= args.port <= 65535:
        raise InputError(f"--port must be 0-65535, got {args.port}")
    token = args.token or os.environ.get(TOKEN_ENV) or None
    check_bind(args.host, token, args.insecure, "assembly_arm")
    return token


def _assembly(args: argparse.Namespace) -> int:
    from handsyn.link import CommandServer
    from handsyn.social.assembly import AssemblyBackend
    from handsyn.viz import VideoWriter, draw_caption
    import asyncio

    require_for("handsyn arms assembly", (None, "qp"), *([("--render", "video")] if args.render else []))
    names = [] if args.serve else parse_tasks(args.tasks)   # checked before the MuJoCo cell is built
    token = _check_assembly_args(args)
    backend = AssemblyBackend(realtime=args.realtime)
    frames: list = []
    steps = [0]

    def grab(name: str) -> None:
        steps[0] += 1
        if args.render and steps[0] % 4 == 0:
            frames.append(draw_caption(backend.sim.render(640, 480),
                                       f"task: {name}   placed: {len(backend.placed)}   t={steps[0] * backend.dt:.1f}s"))

    served_s = None
    stopped_at_s = None
    interrupted = False
    if args.serve:
        server = CommandServer(backend.spec, backend, host=args.host, port=args.port, token=token,
                               stale_timeout=1e9, insecure=args.insecure)
        step = backend.control_step

        def control_step() -> None:   # record the served run
            step()
            grab(backend.current)

        backend.control_step = control_step  # type: ignore[method-assign]

        async def serve() -> None:
            try:
                port = await server.start()
            except OSError as exc:
                raise InputError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}") from None
            print(f"assembly cell listening on tcp://{args.host}:{port}", flush=True)
            try:
                while args.duration is None or time.monotonic() - t0 < args.duration:
                    await asyncio.sleep(0.1)
            finally:
                await server.stop()

        t0 = time.monotonic()
        try:
            asyncio.run(serve())
        except KeyboardInterrupt:
            pass
        served_s = time.monotonic() - t0
        stopped_at_s = backend.simulated_s
        try:   # what was queued when the link stopped is carried out (or reported), never cut silently
            backend.finish(args.finish_limit)
        except KeyboardInterrupt:
            interrupted = True
    else:
        backend.run_tasks(names, on_step=grab)
    state = {"tasks": list(backend.tasks), "task_report": backend.report(),
             "unfinished_tasks": backend.unfinished,
             "placed": [int(k) for k in backend.placed], "held": backend.held,
             "parts_m": [[round(float(v), 4) for v in p.pos] for p in backend.parts], "log": backend.log,
             "simulated_s": round(backend.simulated_s, 2)}
    if served_s is not None:
        state["served_s"] = round(served_s, 2)   # wall time on the link: simulated time lags it under load
        state["simulated_when_link_stopped_s"] = round(stopped_at_s, 2)
    if args.render:
        with VideoWriter(args.render, fps=25) as vw:
            for f in frames:
                vw.write(f)
    text = json.dumps(state, indent=2)
    if args.json:
        atomic_write_text(args.json, text + "\n")
    print(text)
    if backend.unfinished:
        left = [f"{r['task']} ({r['why']})" for r in backend.report() if r["status"] == "unfinished"]
        shown = "; ".join(left[:3]) + (f"; and {len(left) - 3} more" if len(left) > 3 else "")
        print(f"handsyn: {len(left)} task(s) unfinished: {shown}", file=sys.stderr)
        return EXIT_TASKS_UNFINISHED
    if interrupted:
        return 130
    return 0


def parse_xyz(text: str) -> list[float]:
    """``--to`` as three finite numbers, metres."""
    try:
        v = [float(x) for x in text.split(",")] if len(text) <= 200 else []
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise InputError(f"--to takes three numbers x,y,z in metres, got {excerpt(text, 62)}")
    return v


def _follow_skeleton(args: argparse.Namespace) -> int:
    """``arms handshake --skeleton``: the following handshake on a recorded hand, measured beside the static one."""
    import numpy as np
    from handsyn.body.recording import RIGHT_HAND
    from handsyn.body.recording import handshake_frame
    from handsyn.body.recording import read_recording
    from handsyn.body.recording import skeleton_in_robot_frame
    from handsyn.link import CommandClient
    from handsyn.link import JointStateRecorder
    from handsyn.robots.dual_arm import DualArmIK
    from handsyn.social.follow import COME_CLOSER
    from handsyn.social.follow import follow_recording
    from handsyn.social.follow import static_handshake_on_recording
    for flag in ("render",):
        if getattr(args, flag):
            raise InputError(f"--{flag} is not available with --skeleton (use handsyn social run for the video)")
    if not (math.isfinite(args.distance) and 0.2 <= args.distance <= 5.0):
        raise InputError(f"--distance must be the person's distance in front of the robot, 0.2-5 m, got "
                         f"{args.distance}")
    rec = read_recording(args.skeleton)
    robot = skeleton_in_robot_frame(rec.in_kinect_order(), args.distance)
    hands = robot[:, RIGHT_HAND]
    if not np.isfinite(hands).all(axis=1).any():
        raise InputError(f"{args.skeleton}: the right hand is never tracked")
    t0 = float(rec.times[handshake_frame(robot)]) if args.at is None else args.at
    if not (math.isfinite(t0) and rec.times[0] <= t0 <= rec.times[-1]):
        raise InputError(f"--at {args.at} s lies outside the recording (0-{rec.times[-1]:g} s)")
    ik = DualArmIK("dual_iiwa", solver=args.solver)
    client = CommandClient(args.link) if args.link else None
    recorder = JointStateRecorder(args.record) if args.record else None
    t_wall = time.time()

    def on_command(t: float, q) -> None:
        if recorder is not None:
            recorder.write(ik.spec.joints, q, t_wall + t)
        if client is not None:
            client.send_joint_command(q)
            time.sleep(0.01)

    res = _commanding(lambda: follow_recording(rec.times, hands, t0, ik=ik, on_command=on_command), recorder, client)
    static = static_handshake_on_recording(rec.times, hands, t0, ik=DualArmIK("dual_iiwa", solver=args.solver))
    summary = {"skeleton": str(args.skeleton), "start_s": round(t0, 3), "distance_m": args.distance,
               "solver": args.solver, "follow": res.summary(),
               "static_to_start_position": {k: v for k, v in static.summary().items()
                                            if k not in ("events", "come_closer")}}
    closer = summary["follow"]["come_closer"]
    if args.speech:
        wav = _come_closer_wav(args.speech, [t - t0 for t in closer], res.times[-1] - t0)
        summary["speech"] = wav
    if client is not None:
        summary["link"] = {"sent": client.sent, "acks": client.acks, "errors": dict(client.errors)}
    if closer:
        print(f"handsyn: the person's hand was out of reach: asked {len(closer)} time(s) to come closer "
              f"(\"{COME_CLOSER}\")", file=sys.stderr)
    text = json.dumps(summary, indent=2)
    if args.json:
        atomic_write_text(args.json, text + "\n")
    print(text)
    return 0 if res.reach_time is not None else EXIT_UNREACHED


def _come_closer_wav(path: str, starts: list[float], duration: float) -> str:
    """The come-closer line spoken at each of ``starts`` (s) on one track of ``duration`` s (int16 WAV)."""
    import numpy as np
    from handsyn.social.follow import COME_CLOSER
    from handsyn.social.speech import Utterance
    from handsyn.social.speech import synthesize
    require_for("handsyn arms handshake --speech", ("--speech", "speech"))
    utt = synthesize(COME_CLOSER)
    rate = utt.sample_rate
    n = int(np.ceil(max([duration] + [s + utt.duration for s in starts]) * rate))
    mix = np.zeros(n, dtype=np.int32)
    for s in starts:
        i = int(round(s * rate))
        mix[i:i + len(utt.audio)] += utt.audio.astype(np.int32)[: n - i]
    Utterance(COME_CLOSER, np.clip(mix, -32768, 32767).astype(np.int16), rate, ()).write_wav(path)
    return str(path)


def _handshake(args: argparse.Namespace) -> int:
    from handsyn.link import CommandClient, JointStateRecorder
    from handsyn.robots.dual_arm import DualArmIK
    from handsyn.social.handshake import plan_handshake, replay_in_mujoco
    from handsyn.viz import VideoWriter, draw_caption
    require_for("handsyn arms handshake", *([(None, "qp")] if args.solver == "daqp" else []),
                *([("--render", "video")] if args.render else []), *([("--record", "mcap")] if args.record else []))
    if args.skeleton:
        return _follow_skeleton(args)
    target = parse_xyz(args.to)
    ik = DualArmIK("dual_iiwa", solver=args.solver)
    client = CommandClient(args.link) if args.link else None
    recorder = JointStateRecorder(args.record) if args.record else None
    t_wall = time.time()
    dt = 0.01

    def on_command(t: float, q) -> None:
        if recorder is not None:
            recorder.write(ik.spec.joints, q, t_wall + t)
        if client is not None:
            client.send_joint_command(q)
            time.sleep(dt)   # stream at the control rate

    plan = _commanding(lambda: plan_handshake(target, ik=ik, dt=dt, on_command=on_command), recorder, client)
    replay = replay_in_mujoco(plan, render_every=4 if args.render else 0)
    summary = {**plan.summary(), **replay.summary(plan), "solver": args.solver,
               "within_limits": bool(all(ik.spec.within_limits(q) for q in plan.commands))}
    if client is not None:
        summary["link"] = {"sent": client.sent, "acks": client.acks, "errors": dict(client.errors)}
    if args.render:
        with VideoWriter(args.render, fps=25) as vw:
            for k, frame in enumerate(replay.frames):
                i = k * 4
                frame = draw_caption(frame, f"handshake: {plan.phases[i]}  t={plan.times[i]:.2f}s  "
                                    f"error {replay.error[i] * 1000:.1f} mm")
                vw.write(frame)
    if not plan.reached:
        print(f"handsyn: the hand at {args.to} is out of reach: best effort within the joint limits, "
              f"closest approach {plan.closest * 1000:.0f} mm", file=sys.stderr)   # stdout: the JSON only
    text = json.dumps(summary, indent=2)
    if args.json:
        atomic_write_text(args.json, text + "\n")
    print(text)
    return 0 if plan.reached else EXIT_UNREACHED


def _commanding(run: Callable[[], Any], recorder: Any, client: Any) -> Any:
    """``run()`` while commands go to ``recorder`` (an MCAP, or None) and ``client`` (a link, or None): the
    recording is completed, or dropped when ``run`` fails; the link is closed either way."""
    try:
        out = run()
    except BaseException:
        if recorder is not None:
            recorder.abort()
        raise
    finally:
        if client is not None:
            client.close()
    if recorder is not None:
        recorder.close()
    return out
