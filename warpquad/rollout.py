"""Rollouts: the fused per-world step (controller + dynamics + recorder) and rollout().

One thread per world runs, for every 1 ms step: kinematics, contact, the gait controller,
pushes, joint forces, ABA, integration, and every `record_every` steps writes the link
poses and foot contacts. One launch per thread advances a whole chunk of simulated time.
"""

from __future__ import annotations

import sys
import time as _time

import numpy as np
import warp as wp

from . import falls
from . import features as FE
from .constants import JointType
from .control import kernels as CK
from .control import schedule
from .control.gait import Gait, load_gait
from .control.model import build_control_model
from .errors import WarpquadError
from .morphology import Morphology
from .sim import kernels as K
from .sim.simulator import Simulator
from .trajectory import Trajectory

wp.set_module_options({"enable_backward": False})


@wp.kernel
def rollout_kernel(
    m: K.Model,
    sc: K.Scratch,
    ct: K.Contact,
    pu: K.Pushes,
    cm: CK.ControlModel,
    st: CK.ControlState,
    fm: falls.FallModel,
    fs: falls.FallState,
    q: wp.array2d(dtype=float),
    qd: wp.array2d(dtype=float),
    sch: schedule.Schedule,
    params: wp.array2d(dtype=float),
    step_count: wp.array(dtype=int),
    diverged: wp.array(dtype=int),
    nsteps: int,
    dt: float,
    integrator: int,
    stop_fallen: int,
    record_every: int,
    rec_pos: wp.array3d(dtype=wp.vec3),
    rec_rot: wp.array3d(dtype=wp.quat),
    rec_contact: wp.array3d(dtype=int),
    fe: FE.Features,
    world_offset: int,
    world_stride: int,
):
    """Advance each world by nsteps controlled steps of dt [s]: the physics step of
    warpquad.sim.kernels (step_begin, then step_end) with the gait controller's torques
    in between, recording as it goes and accumulating the objective's features. With
    stop_fallen, a fallen world stops (it costs no more time), like a diverged one."""
    w = world_offset + wp.tid() * world_stride
    nrec = rec_pos.shape[0]
    for _s in range(nsteps):
        if diverged[w] != 0:
            return
        if stop_fallen != 0 and fs.fallen[w] != 0:
            return
        t = float(step_count[w]) * dt
        K.step_begin(m, sc, ct, q, qd, w, dt)
        if step_count[w] % record_every == 0:
            r = step_count[w] / record_every
            if r < nrec:
                for i in range(m.nlinks):
                    rec_pos[r, w, i] = sc.p[w, i]
                    rec_rot[r, w, i] = wp.quat_from_matrix(sc.R[w, i])
                for leg in range(4):
                    rec_contact[r, w, leg] = ct.active[w, cm.foot_cp[leg]]
        # the commands now (segments of a course blend into each other), into params[w]
        seg = schedule.schedule_segment(sch, w, t)
        turn = schedule.schedule_step(sch, params, w, t, seg)
        # a new segment's speed loop starts from its own gait's speed_int0, not from the
        # last one's integral: the speed error integrated in the last segment (a walk below
        # its target) would otherwise push the next gait past its own (the tour's pace
        # overshot to 1.63 m/s of 1.4 and fell at the trot); from 0, a gait that runs on
        # its integral (the gallops hold it at its cap) winds it up for seconds after a
        # transition, below its speed (docs/skills.md)
        if seg != st.segment[w]:
            st.segment[w] = seg
            st.v_int[w] = schedule.segment_speed_int0(sch, w, seg)
        st.v_int[w] = st.v_int[w] + schedule.segment_speed_int0_step(sch, w, t, seg, dt)
        CK.control(m, sc, cm, st, ct.active, q, qd, params, w, t, dt, turn)
        falls.judge_fall(m, sc, fm, fs, ct.active, w, t)
        FE.accumulate(m, sc, cm, st, fe, ct.active, params, w, t, step_count[w], dt)
        if K.step_end(m, sc, ct, pu, q, qd, st.tau, 0, q, w, t, dt, integrator) == 0:
            diverged[w] = 1
            return
        step_count[w] = step_count[w] + 1


START_JOINT_NOISE = 0.01  # [rad] hinge angles of a perturbed standing start, uniform +-
START_BALL_NOISE = 0.005  # ball-joint quaternion vector parts, uniform +-
START_SPEED_NOISE = 0.02  # [m/s] pelvis velocity, uniform +- per axis


def start_perturbation(dog: Morphology, rng: np.random.Generator, n: int):
    """(dq (n, nq), dqd (n, nv)): n small random offsets of the standing start, drawn from
    rng: every hinge angle, every ball joint's quaternion vector part (renormalized by
    the Simulator), the pelvis velocity."""
    dq = np.zeros((n, dog.nq))
    dqd = np.zeros((n, dog.nv))
    for i, t in enumerate(dog.joint_type):
        s = dog.q_start[i]
        if t == JointType.HINGE:
            dq[:, s] = rng.uniform(-START_JOINT_NOISE, START_JOINT_NOISE, n)
        elif t == JointType.BALL:
            dq[:, s + 1 : s + 4] = rng.uniform(-START_BALL_NOISE, START_BALL_NOISE, (n, 3))
    dqd[:, :3] = rng.uniform(-START_SPEED_NOISE, START_SPEED_NOISE, (n, 3))
    return dq, dqd


class Rollout:
    """A batch of controlled dogs: a Simulator plus controller state and recorder.

    Most users call rollout(); this class is for stepping in chunks (search loops,
    benchmarks) without rebuilding the arrays.
    """

    def __init__(
        self,
        dog: Morphology,
        gait,
        *,
        worlds: int = 1,
        device: str = "cpu",
        threads: int | None = None,
        dt: float = 1e-3,
        integrator: str = "euler",
    ):
        from .course import Course

        self.dog = dog
        self.course: Course | None = gait if isinstance(gait, Course) else None
        self.gait: Gait = self.course.gait if self.course is not None else load_gait(gait)
        self.sim = Simulator(dog, worlds=worlds, device=device, threads=threads, dt=dt, integrator=integrator)
        self.worlds = worlds
        sim = self.sim
        self.cm = build_control_model(dog, sim.foot_contact_index, sim.device)
        self.fall_model = falls.build_fall_model(dog, sim.contact_link, sim.device)
        self.falls = falls.allocate(worlds, sim.device)
        with wp.ScopedDevice(sim.device):
            st = CK.ControlState()
            st.phase = wp.zeros(worlds, dtype=float)
            st.swing = wp.zeros((worlds, 4), dtype=int)
            st.liftoff_pos = wp.zeros((worlds, 4), dtype=wp.vec3)
            st.yaw_d = wp.zeros(worlds, dtype=float)
            st.path = wp.zeros(worlds, dtype=wp.vec3)
            st.v_int = wp.zeros(worlds, dtype=float)
            st.rough_share = wp.ones(worlds, dtype=float)
            st.segment = wp.zeros(worlds, dtype=int)
            st.stance_t = wp.zeros((worlds, 4), dtype=float)
            st.lead = wp.zeros(worlds, dtype=float)
            st.tau = wp.zeros((worlds, dog.nv), dtype=float)
            self.state = st
            self._params = wp.zeros((worlds, self.gait.params.size), dtype=float)
        wp.load_module(sys.modules[__name__], device=sim.device)

    def reset(self, params=None, *, seed: int | None = 0, start_seeds=None, course_delay=None):
        """Standing start at rest with small perturbations, phase 0, given params.

        Args:
            params: None (the gait's defaults; a course: its segments), (P,) or (worlds, P).
            seed: one generator for the whole batch, world after world (None: no
                perturbation); a world's start then depends on its slot.
            start_seeds: (worlds,) ints, one generator per world instead, so that a world's
                start depends only on its own seed (< 0: no perturbation). Takes
                precedence over seed.
            course_delay: a course only: (worlds,) [s] >= 0, world w holds the first
                segment this much longer and starts every later one that much later
                (course.analyze's delay), so that its transitions fall at other phases
                of the gait cycle than the other worlds'.
        """
        if self.course is not None and params is None:
            # a course's segments set every parameter, the speed too (which a gait's
            # search bounds may fix elsewhere): no bounds check
            t0, P, turn, timing = self.course.schedule()
            p = np.tile(P[0], (self.worlds, 1))
            T0 = np.tile(t0, (self.worlds, 1))
            if course_delay is not None:
                d = np.asarray(course_delay, dtype=float).reshape(-1)
                if d.shape != (self.worlds,) or not np.all(d >= 0.0):
                    raise WarpquadError(f"Rollout.reset: course_delay must be {self.worlds} values >= 0 [s]")
                T0[:, 1:] += d[:, None]
            self.schedule = schedule.build(
                T0,
                np.tile(P, (self.worlds, 1, 1)),
                np.tile(turn, (self.worlds, 1)),
                self.sim.device,
                timing=np.tile(timing, (self.worlds, 1, 1)),
            )
        else:
            if course_delay is not None:
                raise WarpquadError("Rollout.reset: course_delay is for a course's own segments")
            p = self.gait.params.batch(params, self.worlds)
            self.schedule = schedule.allocate(self.worlds, p, self.sim.device)
        self._params.assign(p.astype(np.float32))
        self.params = p
        self.sim.reset()
        q, qd = self.sim.get_state()
        if start_seeds is not None:
            start_seeds = np.asarray(start_seeds, dtype=np.int64).reshape(-1)
            if start_seeds.shape != (self.worlds,):
                raise WarpquadError(f"Rollout.reset: start_seeds must have {self.worlds} entries")
            for w, sd in enumerate(start_seeds):
                if sd >= 0:
                    dq, dqd = start_perturbation(self.dog, np.random.default_rng(int(sd)), 1)
                    q[w] += dq[0]
                    qd[w] += dqd[0]
        elif seed is not None:
            dq, dqd = start_perturbation(self.dog, np.random.default_rng(seed), self.worlds)
            q += dq
            qd += dqd
        self.sim.set_state(q, qd)
        if self.course is not None:
            self.sim.set_ground(self.course.terrain)
        st = self.state
        st.phase.zero_()
        st.swing.zero_()
        st.yaw_d.zero_()
        st.path.zero_()
        st.v_int.zero_()
        st.rough_share.fill_(1.0)
        st.segment.zero_()
        st.stance_t.zero_()
        st.lead.zero_()
        falls.reset(self.falls)

    def run(
        self,
        seconds: float,
        *,
        record_hz: float = 100.0,
        features_from: float | None = None,
        progress=None,
        stop_fallen: bool = False,
    ) -> Trajectory:
        """Simulate `seconds` from the current state; return the recorded Trajectory.

        Args:
            seconds: simulated time [s].
            record_hz: rate of the recorded link poses and foot contacts [Hz]; 0 records
                nothing (the features still accumulate).
            features_from: accumulate the objective's features (Trajectory.features) from
                this time on [s]; None: no features.
            progress: callback(sim_seconds_done, sim_seconds_total, wall_seconds).
            stop_fallen: stop stepping a world once it has fallen (its record and
                features freeze there), so lost worlds cost no more time.
        """
        sim = self.sim
        steps = int(round(seconds / sim.dt))
        if record_hz > 0:
            every = max(1, int(round(1.0 / (record_hz * sim.dt))))
            nrec = steps // every + 1
        else:
            every, nrec = 1 << 30, 0
        fe = FE.allocate(
            self.worlds,
            t_start=1e30 if features_from is None else features_from,
            head=self.dog.link_index("head"),
            device=sim.device,
        )
        L = self.dog.nlinks
        start_step = int(sim.device_state.step_count.numpy().min())
        if start_step != 0:
            raise WarpquadError("Rollout.run: call reset() before each run")
        with wp.ScopedDevice(sim.device):
            rec_pos = wp.zeros((nrec, self.worlds, L), dtype=wp.vec3)
            rec_rot = wp.zeros((nrec, self.worlds, L), dtype=wp.quat)
            rec_contact = wp.zeros((nrec, self.worlds, 4), dtype=int)
        chunk = max(every, int(round(1.0 / sim.dt)))  # about 1 s of simulated time per launch
        done = 0
        t0 = _time.perf_counter()
        while done < steps:
            n = min(chunk, steps - done)
            self._launch(n, every, rec_pos, rec_rot, rec_contact, fe, stop_fallen)
            done += n
            if progress is not None:
                progress(done * sim.dt, seconds, _time.perf_counter() - t0)
        wall = _time.perf_counter() - t0
        if nrec:
            self._final_record(steps, every, nrec, rec_pos, rec_rot, rec_contact)
        quat = rec_rot.numpy()[..., [3, 0, 1, 2]].astype(np.float64)
        quat *= np.where(quat[..., :1] < 0, -1.0, 1.0)
        return Trajectory(
            time=np.arange(nrec) * every * sim.dt,
            body_pos=rec_pos.numpy().astype(np.float64),
            body_quat=quat,
            foot_contact=rec_contact.numpy().astype(bool),
            fallen=self.falls.fallen.numpy().astype(bool) | sim.diverged,
            fall_time=self.falls.fall_time.numpy().astype(np.float64),
            diverged=sim.diverged,
            body_names=list(self.dog.link_names),
            gait=self.course.name if self.course is not None else self.gait.name,
            target_speed=float(self.gait.target_speed),
            params=self.params.copy(),
            param_names=list(self.gait.params.names),
            dt=sim.dt,
            wall_s=wall,
            features=None if features_from is None else FE.summarize(fe),
        )

    def _launch(self, n, every, rec_pos, rec_rot, rec_contact, fe, stop_fallen):
        ds = self.sim.device_state
        ds.launch(
            rollout_kernel,
            [
                ds.model,
                ds.scratch,
                ds.contact,
                ds.pushes,
                self.cm,
                self.state,
                self.fall_model,
                self.falls,
                ds.q,
                ds.qd,
                self.schedule,
                self._params,
                ds.step_count,
                ds.diverged,
                n,
                ds.dt,
                ds.integrator,
                int(stop_fallen),
                every,
                rec_pos,
                rec_rot,
                rec_contact,
                fe,
            ],
        )

    def _final_record(self, steps, every, nrec, rec_pos, rec_rot, rec_contact):
        """The last sample (t = seconds) when it falls on the end: from the final state."""
        if steps % every != 0 or steps // every >= nrec:
            return
        r = steps // every
        s = self.sim.link_states()
        pos = rec_pos.numpy()
        rot = rec_rot.numpy()
        con = rec_contact.numpy()
        pos[r] = s["pos"]
        rot[r] = s["quat"][..., [1, 2, 3, 0]]
        depth = self.sim.contact_state()["depth"]
        con[r] = depth[:, self.sim.foot_contact_index] > 0
        rec_pos.assign(pos)
        rec_rot.assign(rot)
        rec_contact.assign(con)

    def close(self):
        """Stop the worker threads."""
        self.sim.close()


def rollout(
    dog: Morphology,
    gait,
    seconds: float | None = None,
    params=None,
    worlds: int = 1,
    seed: int | None = 0,
    pushes=None,
    record_hz: float = 100.0,
    *,
    device: str = "cpu",
    threads: int | None = None,
    features_from: float | None = None,
    progress=None,
    terrain=None,
    course_delay=None,
) -> Trajectory:
    """Simulate `worlds` dogs running `gait` for `seconds` from a standing start.

    Args:
        dog: the Morphology (load_dog()).
        gait: a gait name (walk, trot, pace, canter, transverse_gallop, rotary_gallop), a
            gait file path, a Gait, or a Course (warpquad.course: segments and terrain).
        seconds: simulated time [s] (a course: default its duration, plus the largest
            course_delay).
        params: controller parameters, (P,) or (worlds, P); None = the gait's defaults.
        worlds: number of parallel dogs.
        seed: seed of the small start perturbations (None: none).
        pushes: list of dicts {link, force [N], start [s], duration [s], worlds (optional),
            frame (optional: "world" (default) or "heading")}; see Simulator.add_push.
        record_hz: recording rate [Hz].
        device, threads: where to run.
        features_from: accumulate the objective's gait features from this time [s].
        progress: callback(sim_seconds_done, sim_seconds_total, wall_seconds).
        terrain: None (flat, or a course's own), a warpquad.terrain.Terrain, or
            {step_x [m], step_height [m], worlds (optional)}: a step in the ground
            (Simulator.set_terrain); scalars or one value per world.
        course_delay: a course only: (worlds,) [s], Rollout.reset's (course.spread_delay).

    Returns:
        The Trajectory (time, body_pos, body_quat, foot_contact, fallen, ...).
    """
    from .terrain import Terrain

    r = Rollout(dog, gait, worlds=worlds, device=device, threads=threads)
    if seconds is None:
        if r.course is None:
            raise WarpquadError("rollout: seconds is needed for a gait (only a course has a duration of its own)")
        # a course's delayed worlds run to the end of their own last segment
        seconds = r.course.duration + (0.0 if course_delay is None else float(np.max(course_delay)))
    try:
        r.reset(params, seed=seed, course_delay=course_delay)
        if isinstance(terrain, Terrain):
            r.sim.set_ground(terrain)
        elif terrain is not None:
            r.sim.set_terrain(terrain.get("step_x", 0.0), terrain.get("step_height", 0.0), worlds=terrain.get("worlds"))
        for pu in pushes or ():
            r.sim.add_push(
                pu["link"],
                pu["force"],
                pu["start"],
                pu["duration"],
                worlds=pu.get("worlds"),
                frame=pu.get("frame", "world"),
            )
        return r.run(seconds, record_hz=record_hz, features_from=features_from, progress=progress)
    finally:
        r.close()
