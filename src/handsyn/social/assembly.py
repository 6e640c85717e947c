"""The thesis's collaborative assembly, executed: task commands drive a pick-and-place sequence in MuJoCo.

:class:`AssemblyBackend` is a :class:`handsyn.link.RobotBackend` for the ``assembly_arm`` robot (one 7-DoF arm with
a parallel gripper, three parts, a fixture): behind a :class:`CommandServer`, the ``task_command`` messages the
dynamic-gesture command loop sends are carried out:

* ``next`` — pick the next part and place it on the fixture (the stack grows); a part already held is placed;
* ``previous`` — take the last placed part back to where it came from;
* ``hover`` — move above the next part to pick, gripper open;
* ``open`` — open the gripper now (a held part is set down straight below);
* ``home`` — drop whatever motion is queued and go to the home posture (a held part stays held);
* ``stop`` — drop whatever motion is queued and hold still.

``home`` and ``stop`` always win: they clear the queue whatever is running. Every task is accounted for in
:meth:`AssemblyBackend.report`: ``done``, ``interrupted`` (running when a ``stop`` / ``home`` / joint command
came), ``not run`` (dropped by one of those while queued) or ``unfinished`` (still queued or running when the run
ended, see :meth:`AssemblyBackend.finish`), each with why. Motions are hand-position waypoints
solved by the velocity QP (:class:`DualArmIK` with one hand) at 100 Hz, every command through the safety filter.
Parts are mocap bodies: carried rigidly while gripped (no friction grasp), set down on the surface below.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from handsyn.robots.dual_arm import DualArmIK
from handsyn.robots.safety import SafetyFilter
from handsyn.sim.robot_sim import RobotSim

__all__ = ["AssemblyBackend", "PART_SIZE", "TASK_STATES"]

PART_SIZE = 0.04          # m, cube edge
_HOVER = 0.12             # m above a grasp point
_OPEN, _CLOSED = 0.04, 0.018
TASK_STATES = ("queued", "running", "done", "interrupted", "not run", "unfinished")


@dataclass
class _Part:
    body: int
    home: np.ndarray      # pick position (centre), m
    pos: np.ndarray


@dataclass
class AssemblyBackend:
    """Carry out task commands on the simulated assembly cell.

    Parameters
    ----------
    sim : RobotSim
        The ``assembly_arm`` simulation.
    realtime : float
        Simulated seconds per second of server time (as :class:`handsyn.sim.SimBackend`).
    """

    sim: RobotSim = field(default_factory=lambda: RobotSim("assembly_arm"))
    realtime: float = 1.0
    dt: float = 0.01
    tasks: list[str] = field(default_factory=list)
    log: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.spec = self.sim.spec
        self.ik = DualArmIK(self.spec, hand_sites=("grip",), gain=5.0, max_speed=0.4)
        m = self.sim.model
        self.parts = []
        for k in range(m.nbody):
            if m.body(k).name.startswith("part"):
                p = np.array(m.body_pos[k])
                self.parts.append(_Part(int(m.body_mocapid[k]), p.copy(), p.copy()))
        self.fixture = np.array(m.geom("fixture").pos) + np.array([0, 0, 0.01])   # top of the fixture plate
        self.table_top = float(m.geom("table").pos[2] + m.geom("table").size[2])
        self.placed: list[int] = []
        self.held: int | None = None
        self._queue: deque[tuple[str, object, int | None]] = deque()   # (kind, argument, task index)
        self.records: list[dict[str, object]] = []   # one per task(): {"task", "status", "why"?}
        self.simulated_s = 0.0
        self.q = self.spec.safe.copy()
        self.safety = SafetyFilter(self.spec, initial=self.q)
        self._last: float | None = None
        self._acc = 0.0
        self.current = "waiting"   # the task being carried out (for captions and status)
        self._sync_parts()

    # ---- RobotBackend ----------------------------------------------------------------------------------------
    def apply(self, positions: np.ndarray, t: float) -> None:
        """Joint commands are accepted too (teleoperation): they replace any queued motion."""
        self._drop("a joint command")
        self._queue.append(("joints", np.asarray(positions, dtype=float), None))

    def task(self, name: str, score: float | None = None) -> None:
        self.tasks.append(name)
        tid = len(self.records)
        self.records.append({"task": name, "status": "queued"})
        if name in ("home", "stop", "open"):
            self.current = name
        if name in ("home", "stop"):
            self._drop(name)
            if name == "home":
                self._queue.append(("joints", self.spec.safe.copy(), tid))
            else:
                self.records[tid]["status"] = "done"   # holding still starts now
            self.log.append(name)
            return
        self.log.append(name)
        if name == "open":
            self._queue.append(("grip", _OPEN, tid))
        elif name in ("hover", "next", "previous"):
            self._queue.append(("plan", name, tid))   # planned when it comes up: the state then is what counts
        else:
            self.records[tid].update(status="not run", why=f"unknown task {name!r}")

    def _drop(self, by: str) -> None:
        """Clear the queue; its tasks become ``interrupted`` (was running) or ``not run`` (was waiting)."""
        for tid in dict.fromkeys(e[2] for e in self._queue if e[2] is not None):
            rec = self.records[tid]
            if rec["status"] == "running":
                rec.update(status="interrupted", why=f"{by} came at t={self.simulated_s:.2f} s")
            else:
                rec.update(status="not run", why=f"dropped by {by} while queued")
        self._queue.clear()

    def _pop(self) -> None:
        """Take the head of the queue off; its task is done once none of its items is left (they are adjacent)."""
        _, _, tid = self._queue.popleft()
        if tid is not None and (not self._queue or self._queue[0][2] != tid):
            self.records[tid]["status"] = "done"

    def measured(self) -> np.ndarray:
        return self.sim.positions()

    def step(self, t: float) -> None:
        if self._last is not None:
            self._acc += min(t - self._last, 0.1) * self.realtime
        self._last = t
        while self._acc >= self.dt:
            self._acc -= self.dt
            self.control_step()

    # ---- planning ----------------------------------------------------------------------------------------------
    def _next_part(self) -> int | None:
        left = [k for k in range(len(self.parts)) if k not in self.placed and k != self.held]
        return left[0] if left else None

    def _slot(self, n: int) -> np.ndarray:
        return self.fixture + [0, 0, PART_SIZE / 2 + n * PART_SIZE]

    def _pick_place(self, part: int | None, dest: np.ndarray, placing: bool, tid: int | None) -> None:
        q: list[tuple[str, object]] = []
        if part is not None:   # go and get it
            src = self.parts[part].pos.copy()
            q.extend([("grip", _OPEN), ("move", src + [0, 0, _HOVER]), ("move", src),
                      ("grip", _CLOSED), ("attach", part), ("move", src + [0, 0, _HOVER])])
        q.extend([("move", dest + [0, 0, _HOVER]), ("move", dest), ("grip", _OPEN),
                  ("detach", ("placed" if placing else "home", dest)), ("move", dest + [0, 0, _HOVER])])
        self._queue.extendleft(reversed([(kind, arg, tid) for kind, arg in q]))

    def _expand(self, name: str, tid: int | None) -> str | None:
        """Put the motions of task ``name`` at the head of the queue; a note when there is nothing to do."""
        if name == "hover":
            nxt = self._next_part()
            if nxt is None:
                return "every part is placed: nothing to hover over"
            self._queue.appendleft(("move", self.parts[nxt].pos + [0, 0, _HOVER], tid))
            return None
        if name == "next":
            return self._plan_next(tid)
        return self._plan_previous(tid)

    def _plan_next(self, tid: int | None) -> str | None:
        if self.held is not None:                       # resume a pick that was stopped: place it
            self._pick_place(None, self._slot(len(self.placed)), True, tid)
            return None
        nxt = self._next_part()
        if nxt is None:
            self.log.append("assembly complete: nothing to place")
            return "assembly complete: nothing to place"
        self._pick_place(nxt, self._slot(len(self.placed)), True, tid)
        return None

    def _plan_previous(self, tid: int | None) -> str | None:
        if self.held is not None:                       # put the held part back where it came from
            self._pick_place(None, self.parts[self.held].home, False, tid)
            return None
        if not self.placed:
            self.log.append("nothing placed: nothing to undo")
            return "nothing placed: nothing to undo"
        k = self.placed[-1]
        self._pick_place(k, self.parts[k].home, False, tid)
        return None

    # ---- execution -----------------------------------------------------------------------------------------------
    def control_step(self) -> None:
        """One 10 ms step: advance the current queue item, command the arm, step the physics."""
        target = self.q.copy()
        while self._queue and self._queue[0][0] == "plan":
            _, name, tid = self._queue.popleft()
            self.current = str(name)
            note = self._expand(self.current, tid)
            if tid is not None:
                if note is None:
                    self.records[tid]["status"] = "running"
                else:
                    self.records[tid].update(status="done", why=note)
        if self._queue:
            kind, arg, tid = self._queue[0]
            if tid is not None and self.records[tid]["status"] == "queued":
                self.records[tid]["status"] = "running"
            if kind == "move":
                goal = np.asarray(arg, dtype=float)[None, :]
                st = self.ik.step(self.q, goal, self.dt)
                target = st.posture
                target[-1] = self.q[-1]
                if st.error[0] < 0.003:
                    self._pop()
            elif kind == "grip":
                target[-1] = float(arg)
                if abs(self.q[-1] - float(arg)) < 1e-9 and self._settled_grip(float(arg)):
                    self._pop()
            elif kind == "joints":
                target = np.asarray(arg, dtype=float)
                if np.abs(self.q - target).max() < 1e-6:
                    self._pop()
            elif kind == "attach":
                self.held = int(arg)
                self._pop()
            elif kind == "detach":
                what, dest = arg
                self._release(np.asarray(dest, dtype=float), placed=(what == "placed"))
                self._pop()
        self.q = self.safety(target, self.dt)
        self.sim.set_target(self.q)
        self.sim.step(self.dt)
        self.simulated_s += self.dt
        self._sync_parts()

    def _settled_grip(self, width: float) -> bool:
        return abs(self.sim.positions()[-1] - width) < 0.004

    def _release(self, dest: np.ndarray, placed: bool) -> None:
        k = self.held
        if k is None:
            return
        self.held = None
        self.parts[k].pos = dest.copy()
        if placed:
            self.placed.append(k)
        elif k in self.placed:
            self.placed.remove(k)

    def _sync_parts(self) -> None:
        d = self.sim.data
        if self.held is not None:   # carried rigidly under the grip point
            self.parts[self.held].pos = self.ik.hands(self.sim.positions())[0].copy()
        for p in self.parts:
            d.mocap_pos[p.body] = p.pos

    @property
    def idle(self) -> bool:
        return not self._queue

    def run_tasks(self, names: list[str], max_s: float = 60.0, on_step=None) -> None:
        """Carry out ``names`` one after another in simulated time (each until the cell is idle).

        A task still going after ``max_s`` simulated seconds is ended there: ``unfinished`` in :meth:`report`.
        """
        for n in names:
            self.task(n)
            t = 0.0
            while not self.idle and t < max_s:
                self.control_step()
                t += self.dt
                if on_step is not None:
                    on_step(n)
            if not self.idle:
                self.give_up(f"not finished within {max_s:g} s of simulated time")

    def finish(self, max_s: float, on_step=None) -> bool:
        """Carry out what is still queued, for at most ``max_s`` simulated seconds; True when all of it finished.

        What is left after that is ended (``unfinished`` in :meth:`report`). A KeyboardInterrupt ends it too (the
        tasks left say so) and is raised again.
        """
        t = 0.0
        try:
            while not self.idle and t < max_s:
                self.control_step()
                t += self.dt
                if on_step is not None:
                    on_step(self.current)
        except KeyboardInterrupt:
            self.give_up("interrupted (Ctrl-C) before it finished")
            raise
        if self.idle:
            return True
        self.give_up(f"not finished within --finish-limit {max_s:g} s of simulated time after the link stopped")
        return False

    def give_up(self, why: str) -> None:
        """End every queued task now: each becomes ``unfinished`` with ``why``; the arm holds still."""
        for tid in dict.fromkeys(e[2] for e in self._queue if e[2] is not None):
            was = self.records[tid]["status"]
            self.records[tid].update(status="unfinished", why=f"{why} ({'started' if was == 'running' else 'never started'})")
        self._queue.clear()

    def report(self) -> list[dict[str, object]]:
        """Every task received, in order: ``{"task", "status", "why"}`` (``why`` for all but a plain ``done``)."""
        return [dict(r) for r in self.records]

    @property
    def unfinished(self) -> int:
        """Tasks ended by a limit or an interrupt rather than carried out (or dropped by a stop / home)."""
        return sum(r["status"] in ("unfinished", "queued", "running") for r in self.records)
