"""The dog's morphology: scenes/dog.toml -> Morphology (host numpy), and MJCF export.

A Morphology is the kinematic tree (links in depth-first preorder, link 0 the free-floating
pelvis), the joints with their limits, damping, armature and torque limits, the mass
properties and the contact geometry. It lives on the host; the simulator copies it to the
device. MJCF export writes the same model for MuJoCo, which serves as the oracle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import JOINT_NAMES, JOINT_NQ, JOINT_NV, LEGS, JointType
from .errors import SceneError
from .io import number as _number
from .io import read_toml
from .resources import scenes_dir

_LINK_KEYS_REQUIRED = {"name", "parent", "joint", "pos", "mass", "shape"}
_LINK_KEYS_JOINT = {"damping", "armature", "torque_limit", "kp", "kd"}
_LINK_KEYS_OPTIONAL = {"axis", "range", "limit", "foot"} | _LINK_KEYS_JOINT
_TOP_KEYS = {"dog", "joint_limit", "contact", "link"}
_CONTACT_KEYS = {"friction", "stiffness", "damping", "tangential_stiffness", "tangential_damping"}
_LIMIT_KEYS = {"stiffness", "damping"}


@dataclass
class Geom:
    """A collision shape on a link, in the link frame [m].

    kind: "sphere" or "capsule"; p0/p1: sphere centre (p0 == p1) or capsule segment ends;
    radius [m].
    """

    link: int
    kind: str
    p0: np.ndarray
    p1: np.ndarray
    radius: float


@dataclass
class Morphology:
    """The dog's kinematic tree, mass properties, joints and contact geometry.

    Arrays are indexed by link (L = number of links) or by velocity DOF (nv). Link frames
    are aligned with the pelvis in the zero pose, which is the standing pose.
    """

    path: Path
    name: str
    link_names: list[str]
    parent: np.ndarray  # (L,) int, -1 for the root
    joint_type: np.ndarray  # (L,) int, constants.JointType
    joint_pos: np.ndarray  # (L, 3) joint origin in the parent frame [m]
    joint_axis: np.ndarray  # (L, 3) hinge axis in the link frame (unit), 0 otherwise
    joint_limit: np.ndarray  # (L, 2): hinge [lo, hi] [rad]; ball [0, cone angle]; free [0, 0]
    q_start: np.ndarray  # (L,) int, first qpos index of each link's joint
    dof_start: np.ndarray  # (L,) int, first qvel index
    mass: np.ndarray  # (L,) [kg]
    com: np.ndarray  # (L, 3) centre of mass in the link frame [m]
    inertia: np.ndarray  # (L, 3, 3) rotational inertia about the COM, link axes [kg m^2]
    dof_damping: np.ndarray  # (nv,) [N m s/rad]
    dof_armature: np.ndarray  # (nv,) [kg m^2]
    dof_torque_limit: np.ndarray  # (nv,) [N m]; inf for the root's 6 DOFs
    dof_kp: np.ndarray  # (nv,) standing-PD stiffness [N m/rad]; 0 for the root
    dof_kd: np.ndarray  # (nv,) standing-PD damping [N m s/rad]; 0 for the root
    geoms: list[Geom]
    feet: dict[str, int]  # foot name (LF, RF, LH, RH) -> geom index (the foot sphere)
    limit_stiffness: float  # [N m/rad]
    limit_damping: float  # [N m s/rad]
    friction: float
    contact_stiffness: float  # [N/m]
    contact_damping: float  # [N s/m]
    contact_tangential_stiffness: float  # [N/m]
    contact_tangential_damping: float  # [N s/m]
    stand_height: float = field(default=0.0)  # pelvis height with the feet on the ground [m]

    @property
    def nlinks(self) -> int:
        """Number of links (bodies)."""
        return len(self.link_names)

    @property
    def nq(self) -> int:
        """Length of qpos (MuJoCo convention: free 7, ball 4, hinge 1)."""
        return int(sum(JOINT_NQ[int(t)] for t in self.joint_type))

    @property
    def nv(self) -> int:
        """Length of qvel (free 6, ball 3, hinge 1)."""
        return int(sum(JOINT_NV[int(t)] for t in self.joint_type))

    @property
    def total_mass(self) -> float:
        """Total mass [kg]."""
        return float(self.mass.sum())

    def link_index(self, name: str) -> int:
        """Index of the link called ``name`` (KeyError naming the known links if absent)."""
        try:
            return self.link_names.index(name)
        except ValueError:
            raise KeyError(f"no link {name!r}; links: {', '.join(self.link_names)}") from None

    def stand_qpos(self) -> np.ndarray:
        """qpos (nq,) of the standing pose: pelvis at stand_height, all joints at zero."""
        q = np.zeros(self.nq)
        for i, t in enumerate(self.joint_type):
            s = self.q_start[i]
            if t == JointType.FREE:
                q[s : s + 7] = [0.0, 0.0, self.stand_height, 1.0, 0.0, 0.0, 0.0]
            elif t == JointType.BALL:
                q[s] = 1.0
        return q

    def zero_pose_kinematics(self) -> tuple[np.ndarray, np.ndarray]:
        """Link origins (L, 3) and COMs (L, 3) in the pelvis frame in the zero pose [m]."""
        origin = np.zeros((self.nlinks, 3))
        for i in range(1, self.nlinks):
            origin[i] = origin[self.parent[i]] + self.joint_pos[i]
        return origin, origin + self.com

    def dof_names(self) -> list[str]:
        """A name for each velocity DOF, e.g. 'lf_upper:x', 'lf_lower'."""
        names = []
        for i, t in enumerate(self.joint_type):
            n = self.link_names[i]
            if t == JointType.FREE:
                names += [f"{n}:vx", f"{n}:vy", f"{n}:vz", f"{n}:wx", f"{n}:wy", f"{n}:wz"]
            elif t == JointType.BALL:
                names += [f"{n}:x", f"{n}:y", f"{n}:z"]
            else:
                names.append(n)
        return names


# ---------------------------------------------------------------------------------------
# Loading and validation


def _vec(file, key, value, n=3):
    if not isinstance(value, list) or len(value) != n:
        raise SceneError(file, key, f"must be a list of {n} numbers, got {value!r}")
    return np.array([_number(file, f"{key}[{k}]", x) for k, x in enumerate(value)])


def _table(file, key, value, allowed, required=()):
    if not isinstance(value, dict):
        raise SceneError(file, key, f"must be a table, got {value!r}")
    for k in value:
        if k not in allowed:
            raise SceneError(file, f"{key}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    for k in required:
        if k not in value:
            raise SceneError(file, f"{key}.{k}", "missing")
    return value


def _capsule_inertia(mass, radius, length):
    """(I_axial, I_perpendicular) of a solid capsule about its centroid [kg m^2]."""
    v_cyl = math.pi * radius**2 * length
    v_sph = 4.0 / 3.0 * math.pi * radius**3
    m_cyl = mass * v_cyl / (v_cyl + v_sph)
    m_sph = mass - m_cyl
    i_ax = m_cyl * radius**2 / 2.0 + m_sph * 2.0 * radius**2 / 5.0
    i_perp = m_cyl * (length**2 / 12.0 + radius**2 / 4.0) + m_sph * (
        2.0 * radius**2 / 5.0 + length**2 / 4.0 + 3.0 * length * radius / 8.0
    )
    return i_ax, i_perp


def _shape_mass_properties(mass, geom):
    """COM (3,) and inertia about the COM (3, 3) of a solid shape of the given mass."""
    if geom.kind == "sphere":
        return geom.p0.copy(), np.eye(3) * (0.4 * mass * geom.radius**2)
    axis = geom.p1 - geom.p0
    length = float(np.linalg.norm(axis))
    u = axis / length
    i_ax, i_perp = _capsule_inertia(mass, geom.radius, length)
    inertia = i_perp * np.eye(3) + (i_ax - i_perp) * np.outer(u, u)
    return 0.5 * (geom.p0 + geom.p1), inertia


def load_dog(path=None) -> Morphology:
    """Load and validate a dog scene file (a morphology with the four feet LF, RF, LH, RH).

    Args:
        path: the TOML file; None means the bundled scenes/dog.toml.

    Returns:
        The Morphology, links in depth-first preorder (link 0 the free-floating root).

    Raises:
        SceneError: one line naming the file, the key and what is wrong.
    """
    return load_morphology(path, require_feet=True)


def load_morphology(path=None, *, require_feet: bool = False) -> Morphology:
    """Load and validate any articulated body in the dog's file format (a block, a sled,
    a robot): the same keys, the feet optional unless require_feet. The Simulator runs it;
    the gait controller needs a dog (load_dog).

    Raises:
        SceneError: one line naming the file, the key and what is wrong.
    """
    path = Path(path) if path is not None else scenes_dir() / "dog.toml"
    file = str(path)
    data = read_toml(path)
    for k in data:
        if k not in _TOP_KEYS:
            raise SceneError(file, k, f"unknown key (allowed: {', '.join(sorted(_TOP_KEYS))})")
    for k in ("dog", "contact", "link"):
        if k not in data:
            raise SceneError(file, k, "missing")
    dog = _table(file, "dog", data["dog"], {"name"}, ("name",))
    contact = _table(file, "contact", data["contact"], _CONTACT_KEYS, tuple(sorted(_CONTACT_KEYS)))
    jl = _table(
        file,
        "joint_limit",
        data.get("joint_limit", {"stiffness": 500.0, "damping": 5.0}),
        _LIMIT_KEYS,
        tuple(sorted(_LIMIT_KEYS)),
    )
    raw_links = data["link"]
    if not isinstance(raw_links, list) or not raw_links:
        raise SceneError(file, "link", "must be a non-empty array of tables ([[link]])")

    # Parse each link on its own first.
    parsed = []
    names_seen = {}
    for n, raw in enumerate(raw_links):
        key0 = f"link[{n}]"
        if not isinstance(raw, dict):
            raise SceneError(file, key0, "must be a table")
        name = raw.get("name")
        if not isinstance(name, str) or not name:
            raise SceneError(file, f"{key0}.name", f"must be a non-empty string, got {name!r}")
        key = f"link[{n}] {name!r}"
        _table(file, key, raw, _LINK_KEYS_REQUIRED | _LINK_KEYS_OPTIONAL, tuple(sorted(_LINK_KEYS_REQUIRED)))
        if name in names_seen:
            raise SceneError(file, f"{key}.name", f"duplicate link name (also link[{names_seen[name]}])")
        names_seen[name] = n
        jname = raw["joint"]
        if jname not in JOINT_NAMES:
            raise SceneError(file, f"{key}.joint", f"unknown joint type {jname!r} (allowed: free, ball, hinge)")
        jt = JOINT_NAMES[jname]
        parent = raw["parent"]
        if not isinstance(parent, str):
            raise SceneError(file, f"{key}.parent", f'must be a link name or "" for the root, got {parent!r}')
        if (parent == "") != (jt == JointType.FREE):
            raise SceneError(file, f"{key}.joint", 'the root (parent "") and only the root has joint "free"')
        mass = _number(file, f"{key}.mass", raw["mass"], positive=True)
        pos = _vec(file, f"{key}.pos", raw["pos"])
        axis = np.zeros(3)
        limit = np.zeros(2)
        if jt == JointType.HINGE:
            if "axis" not in raw:
                raise SceneError(file, f"{key}.axis", "missing (a hinge needs an axis)")
            axis = _vec(file, f"{key}.axis", raw["axis"])
            norm = float(np.linalg.norm(axis))
            if norm < 1e-9:
                raise SceneError(file, f"{key}.axis", "must not be zero")
            axis = axis / norm
            if "range" not in raw:
                raise SceneError(file, f"{key}.range", "missing (a hinge needs a range [lo, hi])")
            limit = _vec(file, f"{key}.range", raw["range"], 2)
            if not limit[0] < limit[1]:
                raise SceneError(file, f"{key}.range", f"needs lo < hi, got {raw['range']!r}")
            if "limit" in raw:
                raise SceneError(file, f"{key}.limit", "is for ball joints; a hinge takes range")
        elif jt == JointType.BALL:
            if "limit" not in raw:
                raise SceneError(file, f"{key}.limit", "missing (a ball joint needs a cone limit [rad])")
            cone = _number(file, f"{key}.limit", raw["limit"], positive=True)
            if cone > math.pi:
                raise SceneError(file, f"{key}.limit", f"must be <= pi, got {cone}")
            limit = np.array([0.0, cone])
            for k in ("axis", "range"):
                if k in raw:
                    raise SceneError(file, f"{key}.{k}", "is for hinges; a ball joint takes limit")
        else:
            for k in ("axis", "range", "limit") + tuple(sorted(_LINK_KEYS_JOINT)):
                if k in raw:
                    raise SceneError(file, f"{key}.{k}", "not allowed on the free root joint")
        jp = {}
        if jt != JointType.FREE:
            for k in sorted(_LINK_KEYS_JOINT):
                if k not in raw:
                    raise SceneError(file, f"{key}.{k}", "missing")
                jp[k] = _number(file, f"{key}.{k}", raw[k], nonnegative=True)
            if jp["torque_limit"] <= 0:
                raise SceneError(file, f"{key}.torque_limit", f"must be > 0, got {raw['torque_limit']!r}")
        shape = _table(
            file, f"{key}.shape", raw["shape"], {"type", "from", "to", "center", "radius"}, ("type", "radius")
        )
        radius = _number(file, f"{key}.shape.radius", shape["radius"], positive=True)
        if shape["type"] == "sphere":
            if "center" not in shape or "from" in shape or "to" in shape:
                raise SceneError(file, f"{key}.shape", "a sphere takes center and radius")
            c = _vec(file, f"{key}.shape.center", shape["center"])
            geom = Geom(-1, "sphere", c, c.copy(), radius)
        elif shape["type"] == "capsule":
            if "from" not in shape or "to" not in shape or "center" in shape:
                raise SceneError(file, f"{key}.shape", "a capsule takes from, to and radius")
            p0 = _vec(file, f"{key}.shape.from", shape["from"])
            p1 = _vec(file, f"{key}.shape.to", shape["to"])
            if np.linalg.norm(p1 - p0) < 1e-6:
                raise SceneError(file, f"{key}.shape", "capsule from and to must differ")
            geom = Geom(-1, "capsule", p0, p1, radius)
        else:
            raise SceneError(file, f"{key}.shape.type", f"unknown shape {shape['type']!r} (allowed: sphere, capsule)")
        foot = raw.get("foot")
        if foot is not None:
            if foot not in LEGS:
                raise SceneError(file, f"{key}.foot", f"must be one of {', '.join(LEGS)}, got {foot!r}")
            if geom.kind != "sphere":
                raise SceneError(file, f"{key}.foot", "a foot's shape must be a sphere")
        parsed.append(
            dict(
                name=name,
                parent=parent,
                jt=jt,
                pos=pos,
                axis=axis,
                limit=limit,
                mass=mass,
                geom=geom,
                foot=foot,
                jp=jp,
                key=key,
            )
        )

    # Tree: exactly one root, known parents, no cycles; order links depth-first preorder
    # (children in file order), which is the body order MuJoCo gives the nested MJCF.
    roots = [p for p in parsed if p["parent"] == ""]
    if len(roots) != 1:
        raise SceneError(file, "link", f'needs exactly one root link (parent ""), found {len(roots)}')
    children = {p["name"]: [] for p in parsed}
    for p in parsed:
        if p["parent"] == "":
            continue
        if p["parent"] not in children:
            raise SceneError(file, f"{p['key']}.parent", f"unknown link {p['parent']!r}")
        if p["parent"] == p["name"]:
            raise SceneError(file, f"{p['key']}.parent", "a link cannot be its own parent")
        children[p["parent"]].append(p["name"])
    order = []
    stack = [roots[0]["name"]]
    while stack:
        n = stack.pop()
        order.append(n)
        stack.extend(reversed(children[n]))
    if len(order) != len(parsed):
        stray = next(p for p in parsed if p["name"] not in set(order))
        raise SceneError(file, f"{stray['key']}.parent", "forms a cycle (link not reachable from the root)")
    by_name = {p["name"]: p for p in parsed}
    links = [by_name[n] for n in order]
    index = {n: i for i, n in enumerate(order)}

    feet = {}
    for p in links:
        if p["foot"] is not None:
            if p["foot"] in feet:
                raise SceneError(file, f"{p['key']}.foot", f"foot {p['foot']} given twice")
            feet[p["foot"]] = index[p["name"]]
    missing = [f for f in LEGS if f not in feet]
    if require_feet and missing:
        raise SceneError(file, "link", f"no link marks foot {', '.join(missing)} (key foot)")

    L = len(links)
    q_start = np.zeros(L, dtype=np.int32)
    dof_start = np.zeros(L, dtype=np.int32)
    nq = nv = 0
    for i, p in enumerate(links):
        q_start[i], dof_start[i] = nq, nv
        nq += JOINT_NQ[p["jt"]]
        nv += JOINT_NV[p["jt"]]

    def per_dof(k, root_value):
        out = np.zeros(nv)
        for i, p in enumerate(links):
            s, n = dof_start[i], JOINT_NV[p["jt"]]
            out[s : s + n] = root_value if p["jt"] == JointType.FREE else p["jp"][k]
        return out

    geoms = []
    com = np.zeros((L, 3))
    inertia = np.zeros((L, 3, 3))
    foot_geom = {}
    for i, p in enumerate(links):
        g = p["geom"]
        g.link = i
        com[i], inertia[i] = _shape_mass_properties(p["mass"], g)
        if p["foot"] is not None:
            foot_geom[p["foot"]] = len(geoms)
        geoms.append(g)

    m = Morphology(
        path=path,
        name=str(dog["name"]),
        link_names=order,
        parent=np.array([index[p["parent"]] if p["parent"] else -1 for p in links], dtype=np.int32),
        joint_type=np.array([p["jt"] for p in links], dtype=np.int32),
        joint_pos=np.array([p["pos"] for p in links]),
        joint_axis=np.array([p["axis"] for p in links]),
        joint_limit=np.array([p["limit"] for p in links]),
        q_start=q_start,
        dof_start=dof_start,
        mass=np.array([p["mass"] for p in links]),
        com=com,
        inertia=inertia,
        dof_damping=per_dof("damping", 0.0),
        dof_armature=per_dof("armature", 0.0),
        dof_torque_limit=per_dof("torque_limit", np.inf),
        dof_kp=per_dof("kp", 0.0),
        dof_kd=per_dof("kd", 0.0),
        geoms=geoms,
        feet=foot_geom,
        limit_stiffness=_number(file, "joint_limit.stiffness", jl["stiffness"], nonnegative=True),
        limit_damping=_number(file, "joint_limit.damping", jl["damping"], nonnegative=True),
        friction=_number(file, "contact.friction", contact["friction"], nonnegative=True),
        contact_stiffness=_number(file, "contact.stiffness", contact["stiffness"], positive=True),
        contact_damping=_number(file, "contact.damping", contact["damping"], nonnegative=True),
        contact_tangential_stiffness=_number(
            file, "contact.tangential_stiffness", contact["tangential_stiffness"], positive=True
        ),
        contact_tangential_damping=_number(
            file, "contact.tangential_damping", contact["tangential_damping"], nonnegative=True
        ),
    )
    # Standing height: the pelvis height at which the lowest contact sphere just touches
    # the ground in the zero (standing) pose.
    origin, _ = m.zero_pose_kinematics()
    lowest = min(min(origin[g.link][2] + g.p0[2], origin[g.link][2] + g.p1[2]) - g.radius for g in geoms)
    m.stand_height = -lowest
    return m


# ---------------------------------------------------------------------------------------
# MJCF export


def _f(v):
    return " ".join(f"{float(x):.9g}" for x in np.atleast_1d(v))


def export_mjcf(dog: Morphology, *, actuators: bool = True, timestep: float = 1e-3) -> str:
    """The dog as MJCF text for MuJoCo: same bodies, inertias, joints, joint order, limits
    and contact geometry.

    The contacts take MuJoCo's hardest recommended soft-constraint reference, solref =
    (2 timestep, 1) (time constant, critical damping), which is how firm warpquad's ground
    is: dropped from 10 cm, both rest with the feet 0.1 mm deep after the same settling
    time (tests/test_contact.py).

    Args:
        dog: the Morphology.
        actuators: add position actuators holding the standing pose with the dog's kp, kd
            and torque limits (3 per ball joint, one per rotation-vector component, which is
            how MuJoCo measures a ball joint's actuator length).
        timestep: MuJoCo's timestep [s].

    Returns:
        The MJCF document. qpos/qvel of the model follow the Morphology's order.
    """
    lines = [
        f'<mujoco model="{dog.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{timestep:.9g}" gravity="0 0 -9.81" integrator="Euler"/>',
        "  <default>",
        # Body geoms collide with the ground only: contype 0 never starts a body-body pair.
        f'    <geom contype="0" conaffinity="1" condim="3" friction="{_f(dog.friction)} 0.005 0.0001" '
        f'solref="{2 * timestep:.9g} 1"/>',
        "  </default>",
        "  <worldbody>",
        '    <geom name="ground" type="plane" size="0 0 1" contype="1" conaffinity="1"/>',
    ]
    children = [[] for _ in range(dog.nlinks)]
    for i in range(1, dog.nlinks):
        children[dog.parent[i]].append(i)

    def body(i, depth):
        ind = "  " * depth
        name = dog.link_names[i]
        pos = dog.joint_pos[i] if i else np.array([0.0, 0.0, dog.stand_height])
        out = [f'{ind}<body name="{name}" pos="{_f(pos)}">']
        J = dog.inertia[i]
        out.append(
            f'{ind}  <inertial pos="{_f(dog.com[i])}" mass="{dog.mass[i]:.9g}" '
            f'fullinertia="{_f([J[0, 0], J[1, 1], J[2, 2], J[0, 1], J[0, 2], J[1, 2]])}"/>'
        )
        t = dog.joint_type[i]
        d0 = dog.dof_start[i]
        if t == JointType.FREE:
            out.append(f'{ind}  <freejoint name="{name}"/>')
        else:
            common = f'damping="{dog.dof_damping[d0]:.9g}" armature="{dog.dof_armature[d0]:.9g}"'
            if t == JointType.BALL:
                out.append(f'{ind}  <joint name="{name}" type="ball" range="0 {dog.joint_limit[i][1]:.9g}" {common}/>')
            else:
                out.append(
                    f'{ind}  <joint name="{name}" type="hinge" axis="{_f(dog.joint_axis[i])}" '
                    f'range="{_f(dog.joint_limit[i])}" {common}/>'
                )
        for g in dog.geoms:
            if g.link != i:
                continue
            if g.kind == "sphere":
                out.append(f'{ind}  <geom name="{name}_geom" type="sphere" pos="{_f(g.p0)}" size="{g.radius:.9g}"/>')
            else:
                fromto = f"{_f(g.p0)} {_f(g.p1)}"
                out.append(f'{ind}  <geom name="{name}_geom" type="capsule" fromto="{fromto}" size="{g.radius:.9g}"/>')
        for c in children[i]:
            out += body(c, depth + 1)
        out.append(f"{ind}</body>")
        return out

    lines += body(0, 2)
    lines.append("  </worldbody>")
    if actuators:
        lines.append("  <actuator>")
        for i in range(1, dog.nlinks):
            name = dog.link_names[i]
            d0 = dog.dof_start[i]
            rng = f'forcerange="-{dog.dof_torque_limit[d0]:.9g} {dog.dof_torque_limit[d0]:.9g}"'
            gains = f'kp="{dog.dof_kp[d0]:.9g}" kv="{dog.dof_kd[d0]:.9g}"'
            if dog.joint_type[i] == JointType.BALL:
                for a, gear in zip("xyz", ("1 0 0", "0 1 0", "0 0 1")):
                    lines.append(f'    <position name="{name}_{a}" joint="{name}" gear="{gear}" {gains} {rng}/>')
            else:
                lines.append(f'    <position name="{name}" joint="{name}" {gains} {rng}/>')
        lines.append("  </actuator>")
    lines.append("  <keyframe>")
    lines.append(f'    <key name="stand" qpos="{_f(dog.stand_qpos())}"/>')
    lines.append("  </keyframe>")
    lines.append("</mujoco>")
    return "\n".join(lines) + "\n"
