"""Simulator: N dogs (worlds) stepped together in Warp kernels, with MuJoCo's qpos/qvel API."""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
import warp as wp

from ..constants import INTEGRATOR_NAMES, LEGS, PUSH_FRAME_NAMES, JointType
from ..errors import ShapeError, WarpquadError
from ..morphology import Morphology
from . import kernels as K

PUSH_SLOTS = 8  # pushes a world can hold at once


@dataclass(frozen=True)
class DeviceState:
    """The Simulator's device-side state, for code that launches its own kernels over the
    same worlds (controlled rollouts, sweeps, Ray actors) instead of reaching into it.

    All arrays are indexed [world, ...] and live on `device`.

    Attributes:
        model: the dog on the device (kernels.Model), shared by all worlds.
        scratch: per-world work arrays of one step (kernels.Scratch).
        contact: per-world contact state (kernels.Contact): friction anchors, active flags,
            last forces [N] and depths [m].
        pushes: per-world external pushes (kernels.Pushes).
        q: (N, nq) qpos, MuJoCo's layout [m, -, rad].
        qd: (N, nv) qvel [m/s, rad/s].
        step_count: (N,) steps taken (time = step_count * dt).
        diverged: (N,) 1 once a world blew up (it stays frozen).
        dt: time step [s].
        integrator: constants.Integrator of the step.
        device: the Warp device.
        launch: launch(kernel, inputs_of): runs kernel over all worlds, split in contiguous
            interleaved slices across the CPU threads; inputs are the kernel's inputs
            without the last two (world_offset, world_stride), which launch adds.
    """

    model: K.Model
    scratch: K.Scratch
    contact: K.Contact
    pushes: K.Pushes
    q: wp.array
    qd: wp.array
    step_count: wp.array
    diverged: wp.array
    dt: float
    integrator: int
    device: object
    launch: Callable


def _default_threads(device) -> int:
    if not str(device).startswith("cpu"):
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class Simulator:
    """Many copies of one dog, simulated in parallel with the articulated-body algorithm.

    Args:
        dog: the Morphology (see load_dog).
        worlds: number of independent worlds N.
        dt: time step [s] (the paper's 1 kHz: 1e-3).
        device: Warp device, "cpu" or "cuda[:k]".
        threads: CPU threads that step disjoint slices of the batch (default: all cores).
        contact: ground contact on/off.
        joint_limits: joint-limit penalty forces on/off.
        joint_damping: joint damping on/off.
        gravity: gravity vector [m/s^2].
        integrator: "euler" (semi-implicit, MuJoCo's default; one dynamics evaluation per
            step) or "rk4" (4 evaluations per step; energy and momentum errors O(dt^4)
            instead of O(dt), for accuracy studies).

    State arrays follow MuJoCo's convention for the exported MJCF (see export_mjcf): qpos
    (N, nq), qvel (N, nv). Worlds start in the standing pose at rest.
    """

    def __init__(
        self,
        dog: Morphology,
        *,
        worlds: int = 1,
        dt: float = 1e-3,
        device: str = "cpu",
        threads: int | None = None,
        contact: bool = True,
        joint_limits: bool = True,
        joint_damping: bool = True,
        gravity=(0.0, 0.0, -9.81),
        integrator: str = "euler",
    ):
        if int(worlds) < 1:
            raise WarpquadError(f"Simulator: worlds must be >= 1, got {worlds}")
        if not dt > 0:
            raise WarpquadError(f"Simulator: dt must be > 0, got {dt}")
        if integrator not in INTEGRATOR_NAMES:
            raise WarpquadError(
                f"Simulator: integrator must be one of {', '.join(INTEGRATOR_NAMES)}, got {integrator!r}"
            )
        self.integrator = integrator
        wp.init()
        self.dog = dog
        self.worlds = int(worlds)
        self.dt = float(dt)
        self.device = wp.get_device(device)
        self.threads = max(1, min(int(threads or _default_threads(self.device)), self.worlds))
        self.nq, self.nv, self.nlinks = dog.nq, dog.nv, dog.nlinks
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        with wp.ScopedDevice(self.device):
            self.model = self._build_model(contact, joint_limits, joint_damping, gravity)
            self._alloc()
        wp.load_module(K, device=self.device)
        self.reset()
        self.device_state = DeviceState(
            model=self.model,
            scratch=self._scratch,
            contact=self._contact,
            pushes=self._pushes,
            q=self._q,
            qd=self._qd,
            step_count=self._steps,
            diverged=self._diverged,
            dt=self.dt,
            integrator=int(INTEGRATOR_NAMES[integrator]),
            device=self.device,
            launch=self._launch,
        )

    # -- construction -------------------------------------------------------------------

    def _build_model(self, contact, joint_limits, joint_damping, gravity) -> K.Model:
        d = self.dog
        m = K.Model()
        f32 = np.float32
        m.nlinks = d.nlinks
        m.parent = wp.array(d.parent, dtype=int)
        m.jtype = wp.array(d.joint_type, dtype=int)
        m.qstart = wp.array(d.q_start, dtype=int)
        m.dstart = wp.array(d.dof_start, dtype=int)
        m.jpos = wp.array(d.joint_pos.astype(f32), dtype=wp.vec3)
        m.axis = wp.array(d.joint_axis.astype(f32), dtype=wp.vec3)
        m.lim_lo = wp.array(d.joint_limit[:, 0].astype(f32), dtype=float)
        m.lim_hi = wp.array(d.joint_limit[:, 1].astype(f32), dtype=float)
        m.mass = wp.array(d.mass.astype(f32), dtype=float)
        m.com = wp.array(d.com.astype(f32), dtype=wp.vec3)
        # A block of the rigid spatial inertia at the link origin: Ic + m (c.c 1 - c c^T)
        c = d.com
        cc = np.einsum("li,lj->lij", c, c)
        dot = np.einsum("li,li->l", c, c)[:, None, None]
        I0 = d.inertia + d.mass[:, None, None] * (dot * np.eye(3) - cc)
        m.I0_A = wp.array(I0.astype(f32), dtype=wp.mat33)
        m.dof_damping = wp.array(d.dof_damping.astype(f32), dtype=float)
        m.dof_armature = wp.array(d.dof_armature.astype(f32), dtype=float)
        tl = np.where(np.isfinite(d.dof_torque_limit), d.dof_torque_limit, 1e30)
        m.dof_torque_limit = wp.array(tl.astype(f32), dtype=float)
        m.dof_kp = wp.array(d.dof_kp.astype(f32), dtype=float)
        m.dof_kd = wp.array(d.dof_kd.astype(f32), dtype=float)
        m.gravity = wp.vec3(*[float(x) for x in gravity])
        m.limit_k = d.limit_stiffness
        m.limit_c = d.limit_damping
        links, pos, rad = [], [], []
        for g in d.geoms:
            ends = [g.p0] if g.kind == "sphere" else [g.p0, g.p1]
            for e in ends:
                links.append(g.link)
                pos.append(e)
                rad.append(g.radius)
        self.contact_link = np.array(links, dtype=np.int32)
        # contact point index of each foot's sphere, in the order LF, RF, LH, RH
        starts = np.cumsum([0] + [1 if g.kind == "sphere" else 2 for g in d.geoms])
        self.foot_contact_index = np.array([starts[d.feet[f]] for f in LEGS if f in d.feet], dtype=np.int32)
        m.ncontact = len(links)
        m.cp_link = wp.array(np.array(links, dtype=np.int32), dtype=int)
        m.cp_pos = wp.array(np.array(pos, dtype=f32), dtype=wp.vec3)
        m.cp_radius = wp.array(np.array(rad, dtype=f32), dtype=float)
        m.mu = d.friction
        m.kn = d.contact_stiffness
        m.cn = d.contact_damping
        m.kt = d.contact_tangential_stiffness
        m.ct = d.contact_tangential_damping
        m.step_x = wp.zeros(self.worlds, dtype=float)
        m.step_h = wp.zeros(self.worlds, dtype=float)
        m.slope = wp.zeros(self.worlds, dtype=float)
        m.slope_x0 = wp.zeros(self.worlds, dtype=float)
        m.hf_index = wp.full(self.worlds, -1, dtype=int)
        m.hf = wp.zeros((1, 2, 2), dtype=float)
        m.hf_x0 = 0.0
        m.hf_y0 = 0.0
        m.hf_cell = 1.0
        m.use_contact = int(bool(contact))
        m.use_limits = int(bool(joint_limits))
        m.use_damping = int(bool(joint_damping))
        return m

    def _alloc(self):
        N, L, nq, nv, C = self.worlds, self.nlinks, self.nq, self.nv, self.model.ncontact
        sc = K.Scratch()
        for name in ("R", "E", "IA", "IB", "IC", "Dinv", "G"):
            setattr(sc, name, wp.zeros((N, L), dtype=wp.mat33))
        for name in ("p", "vw", "vv", "cw", "cv", "pw", "pv", "fw", "fv", "u", "Uw", "Uv", "aw", "av"):
            setattr(sc, name, wp.zeros((N, L), dtype=wp.vec3))
        sc.tau = wp.zeros((N, nv), dtype=float)
        sc.qacc = wp.zeros((N, nv), dtype=float)
        sc.qs = wp.zeros((N, nq), dtype=float)
        sc.qds = wp.zeros((N, nv), dtype=float)
        sc.asum = wp.zeros((N, nv), dtype=float)
        sc.vsum = wp.zeros((N, nv), dtype=float)
        sc.solves = wp.zeros(N, dtype=int)
        sc.events = wp.zeros((N, 4), dtype=int)
        self._scratch = sc
        ct = K.Contact()
        ct.stretch = wp.zeros((N, C), dtype=wp.vec3)
        ct.active = wp.zeros((N, C), dtype=int)
        ct.force = wp.zeros((N, C), dtype=wp.vec3)
        ct.depth = wp.zeros((N, C), dtype=float)
        ct.mode = wp.zeros((N, C), dtype=int)
        ct.point = wp.zeros((N, C), dtype=wp.vec3)
        ct.normal = wp.zeros((N, C), dtype=wp.vec3)
        ct.vel = wp.zeros((N, C), dtype=wp.vec3)
        ct.fe = wp.zeros((N, C), dtype=wp.vec3)
        ct.fdir = wp.zeros((N, C), dtype=wp.vec3)
        ct.fslip = wp.zeros((N, C), dtype=float)
        ct.mp = wp.zeros((N, C), dtype=wp.mat33)
        self._contact = ct
        pu = K.Pushes()
        pu.link = wp.full((N, PUSH_SLOTS), -1, dtype=int)
        pu.force = wp.zeros((N, PUSH_SLOTS), dtype=wp.vec3)
        pu.frame = wp.zeros((N, PUSH_SLOTS), dtype=int)
        pu.t0 = wp.zeros((N, PUSH_SLOTS), dtype=float)
        pu.t1 = wp.zeros((N, PUSH_SLOTS), dtype=float)
        self._pushes = pu
        self._q = wp.zeros((N, nq), dtype=float)
        self._qd = wp.zeros((N, nv), dtype=float)
        self._tau = wp.zeros((N, nv), dtype=float)
        self._zero_tau = wp.zeros((N, nv), dtype=float)
        self._pd_target = wp.zeros((N, nq), dtype=float)
        self._pd_on = 0
        self._steps = wp.zeros(N, dtype=int)
        self._diverged = wp.zeros(N, dtype=int)
        self._pos = wp.zeros((N, L), dtype=wp.vec3)
        self._rot = wp.zeros((N, L), dtype=wp.mat33)
        self._comvel = wp.zeros((N, L), dtype=wp.vec3)
        self._angvel = wp.zeros((N, L), dtype=wp.vec3)

    # -- launching ----------------------------------------------------------------------

    def _launch(self, kernel, inputs):
        """Launch ``kernel`` over all worlds: on CPU, one launch per thread over a
        contiguous slice of the batch (contiguous, so that threads never write the same
        cache lines: per-world counters sit side by side). ``inputs`` are the kernel's
        inputs without its last two, (world_offset, world_stride), added here."""
        N = self.worlds
        if self._pool is None:
            wp.launch(kernel, dim=N, inputs=[*inputs, 0, 1], device=self.device)
            return
        bounds = np.linspace(0, N, self.threads + 1).astype(int)
        futs = [
            self._pool.submit(wp.launch, kernel, dim=int(b - a), inputs=[*inputs, int(a), 1], device=self.device)
            for a, b in pairwise(bounds)
            if b > a
        ]
        for f in futs:
            f.result()

    def _check(self, name, arr, cols):
        a = np.asarray(arr, dtype=np.float64)
        if a.ndim == 1 and self.worlds == 1:
            a = a[None]
        if a.shape != (self.worlds, cols):
            raise ShapeError(f"{name}: expected shape ({self.worlds}, {cols}), got {np.shape(arr)}")
        if not np.all(np.isfinite(a)):
            raise ShapeError(f"{name}: contains NaN or Inf")
        return a

    # -- state --------------------------------------------------------------------------

    def reset(self):
        """All worlds back to the standing pose at rest, time 0, no pushes, flags cleared."""
        q0 = np.tile(self.dog.stand_qpos(), (self.worlds, 1))
        self._q.assign(q0.astype(np.float32))
        self._qd.zero_()
        self._pd_target.assign(q0.astype(np.float32))
        self._steps.zero_()
        self._diverged.zero_()
        self._clear_contacts()
        self.clear_pushes()

    def set_state(self, qpos, qvel):
        """Set every world's state: qpos (N, nq), qvel (N, nv), MuJoCo convention.

        Quaternions are normalized. The contact state and the divergence flag are reset.
        """
        q = self._check("qpos", qpos, self.nq).copy()
        qd = self._check("qvel", qvel, self.nv)
        for i, t in enumerate(self.dog.joint_type):
            s = self.dog.q_start[i] + (3 if t == JointType.FREE else 0)
            if t in (JointType.FREE, JointType.BALL):
                n = np.linalg.norm(q[:, s : s + 4], axis=1, keepdims=True)
                if np.any(n < 1e-9):
                    raise ShapeError(f"qpos: zero quaternion of joint {self.dog.link_names[i]!r}")
                q[:, s : s + 4] /= n
        self._q.assign(q.astype(np.float32))
        self._qd.assign(qd.astype(np.float32))
        self._clear_contacts()
        self._diverged.zero_()

    def _clear_contacts(self):
        """No contact remembered: every point free, no spring stretched, no force (a run
        must not inherit the last run's contacts)."""
        ct = self._contact
        for a in (ct.active, ct.mode, ct.stretch, ct.force, ct.depth, ct.fe, ct.mp, ct.fdir, ct.fslip):
            a.zero_()
        self._scratch.solves.zero_()
        self._scratch.events.zero_()

    def get_state(self):
        """(qpos (N, nq), qvel (N, nv)) as float64 numpy arrays."""
        return self._q.numpy().astype(np.float64), self._qd.numpy().astype(np.float64)

    @property
    def time(self) -> np.ndarray:
        """Simulated time of each world (N,) [s] (a diverged world's clock stops)."""
        return self._steps.numpy() * self.dt

    @property
    def diverged(self) -> np.ndarray:
        """(N,) bool: the world blew up (NaN/Inf or runaway speed) and is frozen."""
        return self._diverged.numpy().astype(bool)

    # -- control and forces -------------------------------------------------------------

    def set_pd(self, target=None, *, enabled: bool = True):
        """Joint-space PD toward target qpos (N, nq) with the dog's kp/kd (default: stand).

        Hinges: kp (q* - q) - kd qd. Ball joints: -kp rotvec(q*^-1 q) - kd w, per axis, as
        three MuJoCo position actuators on the rotation vector. Clamped to torque limits.
        """
        if target is None:
            target = np.tile(self.dog.stand_qpos(), (self.worlds, 1))
        self._pd_target.assign(self._check("target", target, self.nq).astype(np.float32))
        self._pd_on = int(bool(enabled))

    def add_push(self, link, force, start, duration, worlds=None, frame: str = "world"):
        """Push link (name or index) with a force [N] at its COM over [start, start +
        duration) [s], in the given worlds (default: all).

        force is (3,) or one row per selected world (k, 3); start and duration are scalars
        or one per selected world. frame "world": force in world axes; "heading": in the
        link's heading frame (x its forward axis projected on the ground, y left, z up),
        evaluated every step, so a sideways push stays sideways whatever the dog's yaw.
        """
        i = self.dog.link_index(link) if isinstance(link, str) else int(link)
        if not 0 <= i < self.nlinks:
            raise WarpquadError(f"add_push: no link index {i}")
        frames = PUSH_FRAME_NAMES
        if frame not in frames:
            raise WarpquadError(f"add_push: frame must be 'world' or 'heading', got {frame!r}")
        sel = np.arange(self.worlds) if worlds is None else np.atleast_1d(np.asarray(worlds, dtype=int))
        if sel.size and (sel.min() < 0 or sel.max() >= self.worlds):
            raise WarpquadError(f"add_push: worlds must be in 0..{self.worlds - 1}")
        try:
            f = np.broadcast_to(np.asarray(force, dtype=np.float32), (sel.size, 3))
            t0 = np.broadcast_to(np.asarray(start, dtype=np.float32), (sel.size,))
            dur = np.broadcast_to(np.asarray(duration, dtype=np.float32), (sel.size,))
        except ValueError:
            raise WarpquadError(
                f"add_push: force must be (3,) or ({sel.size}, 3), start and duration scalars or ({sel.size},)"
            ) from None
        if np.any(dur < 0):
            raise WarpquadError("add_push: duration must be >= 0")
        pu = self._pushes
        links, F, fr, T0, T1 = (a.numpy() for a in (pu.link, pu.force, pu.frame, pu.t0, pu.t1))
        for j, w in enumerate(sel):
            free = np.flatnonzero(links[w] < 0)
            if free.size == 0:
                raise WarpquadError(f"add_push: world {w} already has {PUSH_SLOTS} pushes")
            k = free[0]
            links[w, k], F[w, k], fr[w, k] = i, f[j], frames[frame]
            T0[w, k], T1[w, k] = t0[j], t0[j] + dur[j]
        for a, v in ((pu.link, links), (pu.force, F), (pu.frame, fr), (pu.t0, T0), (pu.t1, T1)):
            a.assign(v)

    def set_terrain(self, step_x=0.0, step_height=0.0, worlds=None):
        """A step in the ground of the given worlds (default all): flat at z = 0 for
        x < step_x [m], at z = step_height [m] from there on (> 0 up, < 0 down, 0 flat).
        Scalars or one value per selected world. Terrain stays across reset()."""
        sel = self._worlds(worlds, "set_terrain")
        try:
            x = np.broadcast_to(np.asarray(step_x, dtype=np.float32), (sel.size,))
            h = np.broadcast_to(np.asarray(step_height, dtype=np.float32), (sel.size,))
        except ValueError:
            raise WarpquadError(f"set_terrain: step_x and step_height must be scalars or ({sel.size},)") from None
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(h))):
            raise WarpquadError("set_terrain: step_x and step_height must be finite")
        m = self.model
        X, H = m.step_x.numpy(), m.step_h.numpy()
        X[sel], H[sel] = x, h
        m.step_x.assign(X)
        m.step_h.assign(H)

    def set_ground(self, terrain, worlds=None):
        """The ground of the given worlds (default all): a warpquad.terrain.Terrain, or a
        list of them, one per selected world. Rough grounds of one batch must share their
        grid (extent and cell); worlds with equal terrains share one height field. The
        ground stays across reset()."""
        from ..terrain import Terrain

        sel = self._worlds(worlds, "set_ground")
        ts = [terrain] * sel.size if isinstance(terrain, Terrain) else list(terrain)
        if len(ts) != sel.size or not all(isinstance(t, Terrain) for t in ts):
            raise WarpquadError(f"set_ground: expected a Terrain or {sel.size} of them")
        m = self.model
        X, H, S, F = m.step_x.numpy(), m.step_h.numpy(), m.slope.numpy(), m.hf_index.numpy()
        S0 = m.slope_x0.numpy()
        rough = [t for t in ts if t.kind == "rough"]
        fields, keys = [], []
        if rough:
            grid = (tuple(rough[0].extent), rough[0].cell)
            if any((tuple(t.extent), t.cell) != grid for t in rough):
                raise WarpquadError("set_ground: the rough grounds of one batch must share extent and cell")
        for w, t in zip(sel, ts):
            X[w] = t.step_x if t.kind == "step" else 0.0
            H[w] = t.step_height if t.kind == "step" else 0.0
            S[w] = t.slope
            S0[w] = t.slope_start
            F[w] = -1
            if t.kind == "rough":
                if t not in keys:
                    keys.append(t)
                    fields.append(t.grid())
                F[w] = keys.index(t)
        for a, v in ((m.step_x, X), (m.step_h, H), (m.slope, S), (m.slope_x0, S0), (m.hf_index, F)):
            a.assign(v)
        if fields:
            m.hf = wp.array(np.stack(fields).astype(np.float32), dtype=float, device=self.device)
            m.hf_x0, m.hf_y0 = float(rough[0].extent[0]), float(rough[0].extent[2])
            m.hf_cell = float(rough[0].cell)
        self.terrains = getattr(self, "terrains", [None] * self.worlds)
        for w, t in zip(sel, ts):
            self.terrains[w] = t

    def _worlds(self, worlds, what):
        sel = np.arange(self.worlds) if worlds is None else np.atleast_1d(np.asarray(worlds, dtype=int))
        if sel.size and (sel.min() < 0 or sel.max() >= self.worlds):
            raise WarpquadError(f"{what}: worlds must be in 0..{self.worlds - 1}")
        return sel

    def clear_pushes(self):
        """Remove all pushes."""
        self._pushes.link.fill_(-1)

    # -- dynamics -----------------------------------------------------------------------

    def forward_dynamics(self, tau) -> np.ndarray:
        """Generalized accelerations qacc (N, nv) for generalized forces tau (N, nv),
        contact off (joint damping and limits as configured; no PD)."""
        t = self._check("tau", tau, self.nv)
        self._tau.assign(t.astype(np.float32))
        qacc = wp.zeros((self.worlds, self.nv), dtype=float, device=self.device)
        m, sc = self.model, self._scratch
        self._launch(K.forward_dynamics_kernel, [m, sc, self._contact, self._q, self._qd, self._tau, qacc])
        return qacc.numpy().astype(np.float64)

    def step(self, n: int = 1, tau=None):
        """Advance every world by n steps of dt. tau (N, nv): generalized forces held over
        the n steps (None: zero). Diverged worlds stay frozen."""
        n = int(n)
        if n < 0:
            raise WarpquadError(f"step: n must be >= 0, got {n}")
        if tau is None:
            tau_arr = self._zero_tau
        else:
            self._tau.assign(self._check("tau", tau, self.nv).astype(np.float32))
            tau_arr = self._tau
        m, sc, ct, pu = self.model, self._scratch, self._contact, self._pushes
        self._launch(
            K.step_kernel,
            [
                m,
                sc,
                ct,
                pu,
                self._q,
                self._qd,
                tau_arr,
                self._pd_on,
                self._pd_target,
                self._steps,
                self._diverged,
                n,
                self.dt,
                int(INTEGRATOR_NAMES[self.integrator]),
            ],
        )

    # -- derived quantities -------------------------------------------------------------

    def link_states(self) -> dict:
        """World-frame link state: pos (N, L, 3) origins [m], rot (N, L, 3, 3), com (N, L, 3)
        [m], com_vel (N, L, 3) [m/s], ang_vel (N, L, 3) [rad/s], quat (N, L, 4) w-x-y-z."""
        m, sc = self.model, self._scratch
        self._launch(K.link_state_kernel, [m, sc, self._q, self._qd, self._pos, self._rot, self._comvel, self._angvel])
        pos = self._pos.numpy().astype(np.float64)
        rot = self._rot.numpy().astype(np.float64)
        com = pos + np.einsum("nlij,lj->nli", rot, self.dog.com)
        return dict(
            pos=pos,
            rot=rot,
            com=com,
            com_vel=self._comvel.numpy().astype(np.float64),
            ang_vel=self._angvel.numpy().astype(np.float64),
            quat=_mat_to_quat(rot),
        )

    def energy(self):
        """(kinetic, potential) energy of each world (N,) [J]; kinetic includes armature."""
        s = self.link_states()
        d = self.dog
        Iw = np.einsum("nlij,ljk,nlmk->nlim", s["rot"], d.inertia, s["rot"])
        w = s["ang_vel"]
        ke = 0.5 * np.einsum("l,nli,nli->n", d.mass, s["com_vel"], s["com_vel"])
        ke += 0.5 * np.einsum("nli,nlij,nlj->n", w, Iw, w)
        _, qd = self.get_state()
        ke += 0.5 * np.einsum("d,nd->n", d.dof_armature, qd**2)
        g = np.array([self.model.gravity[0], self.model.gravity[1], self.model.gravity[2]], dtype=np.float64)
        pe = -np.einsum("l,nli,i->n", d.mass, s["com"], g)
        return ke, pe

    def momentum(self):
        """(linear (N, 3) [kg m/s], angular about the world origin (N, 3) [kg m^2/s])."""
        s = self.link_states()
        d = self.dog
        p = np.einsum("l,nli->nli", d.mass, s["com_vel"])
        Iw = np.einsum("nlij,ljk,nlmk->nlim", s["rot"], d.inertia, s["rot"])
        L = np.cross(s["com"], p) + np.einsum("nlij,nlj->nli", Iw, s["ang_vel"])
        return p.sum(1), L.sum(1)

    def contact_state(self) -> dict:
        """Per contact sphere: depth (N, C) [m], force (N, C, 3) world [N], link (C,);
        feet: foot sphere indices in the order LF, RF, LH, RH."""
        return dict(
            depth=self._contact.depth.numpy().astype(np.float64),
            force=self._contact.force.numpy().astype(np.float64),
            link=self.contact_link.copy(),
            feet=self.foot_contact_index.copy(),
        )

    def close(self):
        """Stop the worker threads."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


def _mat_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) -> unit quaternions (..., 4) w-x-y-z with w >= 0.

    Shepperd's method, vectorized: each matrix uses the largest of (trace, diagonal)
    as pivot, which keeps the division well conditioned.
    """
    shp = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    cand = np.stack([m00 + m11 + m22, m00, m11, m22], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((R.shape[0], 4))
    for case in range(4):
        sel = k == case
        if not sel.any():
            continue
        m = R[sel]
        if case == 0:
            s = np.sqrt(1.0 + m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]) * 2
            q[sel] = np.stack(
                [0.25 * s, (m[:, 2, 1] - m[:, 1, 2]) / s, (m[:, 0, 2] - m[:, 2, 0]) / s, (m[:, 1, 0] - m[:, 0, 1]) / s],
                axis=1,
            )
        elif case == 1:
            s = np.sqrt(1.0 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2]) * 2
            q[sel] = np.stack(
                [(m[:, 2, 1] - m[:, 1, 2]) / s, 0.25 * s, (m[:, 0, 1] + m[:, 1, 0]) / s, (m[:, 0, 2] + m[:, 2, 0]) / s],
                axis=1,
            )
        elif case == 2:
            s = np.sqrt(1.0 + m[:, 1, 1] - m[:, 0, 0] - m[:, 2, 2]) * 2
            q[sel] = np.stack(
                [(m[:, 0, 2] - m[:, 2, 0]) / s, (m[:, 0, 1] + m[:, 1, 0]) / s, 0.25 * s, (m[:, 1, 2] + m[:, 2, 1]) / s],
                axis=1,
            )
        else:
            s = np.sqrt(1.0 + m[:, 2, 2] - m[:, 0, 0] - m[:, 1, 1]) * 2
            q[sel] = np.stack(
                [(m[:, 1, 0] - m[:, 0, 1]) / s, (m[:, 0, 2] + m[:, 2, 0]) / s, (m[:, 1, 2] + m[:, 2, 1]) / s, 0.25 * s],
                axis=1,
            )
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(*shp, 4)
