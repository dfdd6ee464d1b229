"""Build a MuJoCo model of a registry robot from its URDF at load time.

The URDF (from ``pybullet_data``) is parsed by MuJoCo's own URDF importer into an
``MjSpec`` and then completed, all numbers from the robot registry or the robot's sim preset
(``presets/robot_<name>.yaml``):

- a free joint on the base link; a floor plane at z = 0 with a checker texture and a light;
- one torque actuator (``motor``, gear 1) per joint in project order, ``ctrlrange`` =
  +- ``robot.torque_limits``;
- per joint: ``armature`` (reflected rotor inertia), ``damping``, ``frictionloss`` (dry
  friction) from the registry;
- contacts between robot geoms and the floor (floor ``contype=0, conaffinity=1``) and,
  with ``self_collision`` (the default of the simulators, as on hardware), between the
  legs: each leg's geoms against the other legs' (leg ``i``'s geoms ``contype=1 | 2 <<
  i``, ``conaffinity`` the other legs' bits; the trunk's ``contype=1, conaffinity=0``: no
  leg-trunk or same-leg contact), less the body pairs of different legs that touch in the
  nominal stance (:func:`nominal_leg_contacts`, excluded by ``<exclude>``; none for the
  four registry robots). Without it (the paper's setting) every robot geom has
  ``contype=1, conaffinity=0``: no self-collision. Every contact uses the preset's
  friction coefficient;
- ``fusestatic`` off, so the URDF's fixed toe links stay bodies and their collision spheres
  are the feet; visual-only URDF elements are discarded (rendering shows collision shapes);
- ``inertiafromgeom`` off: masses and inertias exactly as in the URDF, except where a
  link's inertia tensor is not physically valid (principal moments violate the triangle
  inequality A + B >= C; the Mini Cheetah's four thighs: principal moments 0.000408,
  0.001791, 0.002295 kg m^2). There the products of inertia are dropped and the URDF's
  own diagonal kept (0.001983, 0.002103, 0.000408: valid, same trace, the moments about the
  link axes unchanged). PyBullet gets the same tensor (its importer would zero it).
- a trunk ``payload`` (kg, default 0: the model is not touched) is added to the base
  body's mass at its centre of mass, with the isotropic inertia of a solid sphere
  (:func:`quadretarget.sim.physics.payload_inertia`) added to its inertia tensor; with a
  ``payload_offset`` (base frame, m, from the base's CoM) it is a body of its own welded to
  the base there (same mass and inertia, no geom);
- ``terrain`` (a :class:`quadretarget.sim.terrain.Terrain`): the floor is that height
  field instead of the plane (same name, friction and contact settings).

Compiling takes ~0.15 s and ~60 MB of memory at its peak (the URDF's meshes: the Mini
Cheetah's 32 000 vertices); :func:`cached_mujoco_model` keeps the compiled model as
MuJoCo's own binary file (``mj_saveModel``, an exact copy of every number) in
``mujoco/<robot>-<key>.mjb`` under :func:`quadretarget.fileio.user_cache_dir` and loads
it in ~10 ms. ``key`` hashes every input of :func:`build_mujoco_model`: the URDF's bytes,
its mesh files (path, size, time), the robot's numbers it reads, the physics step, the
sim parameters, the payload, MuJoCo's version and the source of this module and of
:mod:`quadretarget.sim.physics`. Runs on a height field are compiled every time (a
terrain is seldom run twice); at most :data:`MAX_CACHED_MODELS` models are kept (the
oldest go). A cache that cannot be read or written costs the compilation only.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadretarget.errors import QuadretargetError
from quadretarget.sim._gl import choose_gl_backend
from quadretarget.sim.physics import payload_inertia, physical_inertia

choose_gl_backend()  # before mujoco is imported: MUJOCO_GL is read then

import mujoco  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from quadretarget.robots import Robot
    from quadretarget.sim.params import SimParams
    from quadretarget.sim.terrain import Terrain


@dataclasses.dataclass(frozen=True)
class MujocoModelInfo:
    """Indices into a compiled model built by :func:`build_mujoco_model`.

    Attributes:
      qpos_adr: (12,) qpos address of each joint, project order.
      dof_adr: (12,) qvel address of each joint, project order.
      actuator_ids: (12,) actuator of each joint, project order.
      base_body: body id of the base link.
      foot_geoms: (4,) geom id of each foot sphere, FR FL HR HL.
      floor_geom: geom id of the floor.
      fixed_inertia: names of the links whose inertia tensor was made valid.
      geom_leg: (ngeom,) the leg (0..3, FR FL HR HL) of each geom's body, -1 for the
        trunk's, the floor's and any other.
      self_collision: whether the legs collide with each other.
      excluded: the body pairs of different legs left out of the self-collision
        (``"a/b"``: they touch in the nominal stance).
    """

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator_ids: np.ndarray
    base_body: int
    foot_geoms: np.ndarray
    floor_geom: int
    fixed_inertia: tuple[str, ...]
    geom_leg: np.ndarray
    self_collision: bool = False
    excluded: tuple[str, ...] = ()


FLOOR_NAME = "floor"
CACHE_SUBDIR = "mujoco"
MAX_CACHED_MODELS = 16  # compiled models kept in the cache (~12 MB each)


def _mesh_files(urdf: Path) -> list[list[Any]]:
    """(path, size, time) of every mesh file the URDF names, relative to its folder."""
    out: list[list[Any]] = []
    try:
        names = sorted({el.get("filename", "") for el in ET.parse(urdf).getroot().iter("mesh")})
    except (ET.ParseError, OSError):
        return out  # the compilation reports it
    from quadretarget.robots.description import resolve_mesh

    for name in names:
        path = resolve_mesh(urdf, name)
        try:
            st = os.stat(path if path is not None else urdf.parent / name)
            out.append([name, st.st_size, st.st_mtime_ns])
        except OSError:
            out.append([name, None, None])
    return out


def model_key(robot: Robot, physics_dt: float, params: SimParams, payload: float,
              payload_offset: tuple[float, float, float], self_collision: bool = False) -> str:
    """The cache key (hex) of a compiled model without terrain: see the module docstring.
    Raises OSError where a source cannot be read."""
    from quadretarget.sim import physics

    def arr(a: Any) -> list:
        return np.asarray(a, dtype=float).ravel().tolist()

    h = hashlib.sha256()
    h.update(Path(robot.urdf_path).read_bytes())
    for module in (sys.modules[__name__], physics):
        h.update(Path(str(module.__file__)).read_bytes())
    parts = {
        "mujoco": mujoco.__version__, "meshes": _mesh_files(Path(robot.urdf_path)),
        "robot": [robot.name, robot.base_link, list(robot.joint_names),
                  list(robot.foot_links), arr(robot.armature), arr(robot.joint_damping),
                  arr(robot.joint_friction), arr(robot.torque_limits)],
        "physics_dt": float(physics_dt), "params": dataclasses.asdict(params),
        "payload": float(payload), "payload_offset": arr(payload_offset),
    }
    if self_collision:  # the key of a model without it is the one it always was
        parts["self_collision"] = True
    h.update(json.dumps(parts, sort_keys=True).encode())
    return h.hexdigest()[:32]


def cached_mujoco_model(
    robot: Robot, physics_dt: float, params: SimParams, payload: float = 0.0,
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    terrain: Terrain | None = None, self_collision: bool = False,
) -> tuple[mujoco.MjModel, MujocoModelInfo]:
    """:func:`build_mujoco_model`, from the cache of compiled models where it holds this
    one (module docstring)."""
    from quadretarget.fileio import user_cache_dir, write_atomic, write_text_atomic

    build = (robot, physics_dt, params, payload, payload_offset)
    if terrain is not None:
        return build_mujoco_model(*build, terrain, self_collision=self_collision)
    try:
        key = model_key(*build, self_collision=self_collision)
    except OSError:
        return build_mujoco_model(*build, self_collision=self_collision)
    folder = user_cache_dir() / CACHE_SUBDIR
    mjb, side = folder / f"{robot.name}-{key}.mjb", folder / f"{robot.name}-{key}.json"
    try:
        notes = json.loads(side.read_text())
        fixed = [str(f) for f in notes["fixed_inertia"]]
        excluded = [str(f) for f in notes.get("excluded", [])]
        model = mujoco.MjModel.from_binary_path(str(mjb))
        return model, _model_info(model, robot, fixed, self_collision, excluded)
    except (OSError, ValueError, KeyError, TypeError):
        pass  # not cached yet (or damaged): compiled and stored
    model, info = build_mujoco_model(*build, self_collision=self_collision)
    try:
        write_atomic(mjb, ".mjb", lambda tmp: mujoco.mj_saveModel(model, tmp, None))
        write_text_atomic(side, json.dumps({"fixed_inertia": list(info.fixed_inertia),
                                            "excluded": list(info.excluded)}))
        _prune(folder)
    except (OSError, ValueError, RuntimeError, QuadretargetError):
        pass  # a cache that cannot be written costs the next run the compilation
    return model, info


def _resolved_urdf_text(urdf: Path) -> str | None:
    """The URDF's text with every mesh path made absolute and its visual elements dropped,
    where a collision mesh is named by a ``package://`` path or otherwise not relative to
    the URDF's folder (MuJoCo's importer reads neither); None where MuJoCo reads it as it
    is. A collision mesh that is not there is an error."""
    from quadretarget.robots.description import resolve_mesh

    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError):
        return None  # MuJoCo reports it
    meshes = [m for c in root.iter("collision") for m in c.iter("mesh")]
    if all((urdf.parent / m.get("filename", "")).is_file()
           and "://" not in m.get("filename", "") for m in meshes):
        return None
    for mesh in meshes:
        path = resolve_mesh(urdf, mesh.get("filename", ""))
        if path is None:
            raise QuadretargetError(f"{urdf.name}: collision mesh {mesh.get('filename')!r} not found")
        mesh.set("filename", str(path))
    for link in root.iter("link"):
        for vis in link.findall("visual"):
            link.remove(vis)
    return ET.tostring(root, encoding="unicode")


def _prune(folder: Path) -> None:
    """Keep the :data:`MAX_CACHED_MODELS` newest compiled models of ``folder``."""
    models = sorted(folder.glob("*.mjb"), key=lambda p: p.stat().st_mtime_ns, reverse=True)
    for old in models[MAX_CACHED_MODELS:]:
        for path in (old, old.with_suffix(".json")):
            path.unlink(missing_ok=True)


def build_mujoco_model(
    robot: Robot, physics_dt: float, params: SimParams, payload: float = 0.0,
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    terrain: Terrain | None = None, self_collision: bool = False,
) -> tuple[mujoco.MjModel, MujocoModelInfo]:
    """Compile the MuJoCo model of ``robot`` (see the module docstring); ``payload`` kg
    on the base at its CoM (+ ``payload_offset``); ``terrain``: a height-field floor;
    ``self_collision``: the legs collide with each other."""
    spec, fixed = _robot_spec(robot, physics_dt, params, payload, payload_offset, terrain)
    excluded: list[str] = []
    if self_collision:
        _leg_collision_masks(spec, robot)
        excluded = nominal_leg_contacts(_compile(spec, robot), robot)
        for pair in excluded:
            a, b = pair.split("/")
            spec.add_exclude(bodyname1=a, bodyname2=b)
    model = _compile(spec, robot)
    return model, _model_info(model, robot, fixed, self_collision, excluded)


def _compile(spec: mujoco.MjSpec, robot: Robot) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise QuadretargetError(f"MuJoCo cannot compile {robot.urdf_path.name}: {msg}") from None


def _robot_spec(
    robot: Robot, physics_dt: float, params: SimParams, payload: float,
    payload_offset: tuple[float, float, float], terrain: Terrain | None,
) -> tuple[mujoco.MjSpec, list[str]]:
    """The model's spec before compilation, no self-collision; and the links whose
    inertia was made valid."""
    try:
        text = _resolved_urdf_text(Path(robot.urdf_path))
        spec = (mujoco.MjSpec.from_file(str(robot.urdf_path)) if text is None
                else mujoco.MjSpec.from_string(text))
    except Exception as exc:  # mujoco raises ValueError with a multi-line text
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise QuadretargetError(f"MuJoCo cannot load {robot.urdf_path}: {msg}") from None
    spec.compiler.fusestatic = False
    # the URDF importer already dropped the visual elements; keep the scene's textures
    spec.compiler.discardvisual = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = physics_dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if params.elliptic_cone else (
        mujoco.mjtCone.mjCONE_PYRAMIDAL
    )

    fixed: list[str] = []
    for body in spec.bodies:
        if body.name == "world" or not body.explicitinertial:
            continue
        full = np.array(body.fullinertia, dtype=float)
        if not np.any(full) or not np.all(np.isfinite(full)):  # principal moments + iquat given
            continue
        good = physical_inertia(full)
        if not np.array_equal(good, full):
            body.fullinertia = good
            fixed.append(body.name)

    base = spec.body(robot.base_link)
    if base is None:
        raise QuadretargetError(f"base link {robot.base_link!r} not in {robot.urdf_path.name}")
    base.add_freejoint(name="base_free")
    if payload > 0 and any(payload_offset):
        _add_payload_body(base, float(payload), payload_offset, robot)
    elif payload > 0:
        _add_payload(base, float(payload), robot)

    mu = params.foot_friction
    for geom in spec.geoms:
        geom.contype = 1
        geom.conaffinity = 0
        geom.friction = [mu, params.torsional_friction, params.rolling_friction]
        geom.solref = [params.contact_timeconst, params.contact_dampratio]

    for i, jname in enumerate(robot.joint_names):
        joint = spec.joint(jname)
        if joint is None:
            raise QuadretargetError(f"joint {jname!r} not in {robot.urdf_path.name}")
        joint.armature = float(robot.armature[i])
        joint.damping = [float(robot.joint_damping[i]), 0.0, 0.0]  # linear coefficient
        joint.frictionloss = float(robot.joint_friction[i])
        act = spec.add_actuator(name=f"motor_{jname}", target=jname)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.gear = [1, 0, 0, 0, 0, 0]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-float(robot.torque_limits[i]), float(robot.torque_limits[i])]

    _add_scene(spec, mu, params, terrain)
    return spec, fixed


def _leg_bodies(robot: Robot, body_names: list[str], parent: list[int],
                joint_body: dict[str, int]) -> list[int]:
    """(nbody,) the leg of each body: the child link of a leg's first joint and every
    body below it; -1 for the others. ``parent``: each body's parent index,
    ``joint_body``: each joint's body index."""
    leg_of = [-1] * len(body_names)
    roots = {}
    for leg in range(4):
        name = robot.joint_names[3 * leg]
        if name not in joint_body:
            raise QuadretargetError(f"joint {name!r} not in {robot.urdf_path.name}")
        roots[joint_body[name]] = leg
    for b in range(len(body_names)):
        k = b
        while k > 0 and k not in roots:
            k = parent[k]
        if k in roots:
            leg_of[b] = roots[k]
    return leg_of


def _spec_leg_bodies(spec: mujoco.MjSpec, robot: Robot) -> dict[str, int]:
    """Body name -> leg of the spec's bodies below a leg's first joint."""
    bodies = list(spec.bodies)
    index = {b.name: i for i, b in enumerate(bodies)}
    parent = [index.get(b.parent.name, 0) if b.name != "world" else 0 for b in bodies]
    joint_body = {j.name: index[j.parent.name] for j in spec.joints}
    legs = _leg_bodies(robot, [b.name for b in bodies], parent, joint_body)
    return {b.name: leg for b, leg in zip(bodies, legs, strict=True) if leg >= 0}


def _leg_collision_masks(spec: mujoco.MjSpec, robot: Robot) -> None:
    """Each leg's geoms collide with the floor and the other legs' geoms (module
    docstring)."""
    legs = _spec_leg_bodies(spec, robot)
    every = sum(2 << k for k in range(4))
    for geom in spec.geoms:
        leg = legs.get(geom.parent.name, -1)
        if leg >= 0:
            geom.contype = 1 | (2 << leg)
            geom.conaffinity = every & ~(2 << leg)


def nominal_leg_contacts(model: mujoco.MjModel, robot: Robot) -> list[str]:
    """The body pairs (``"a/b"``, sorted) of different legs that touch with the robot in its
    nominal stance (``robot.nominal_q``, level, its base at ``robot.nominal_height``)."""
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    data.qpos[2] = robot.nominal_height
    data.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    q = np.asarray(robot.to_urdf(np.asarray(robot.nominal_q, dtype=float).reshape(12)), float)
    for j, name in enumerate(robot.joint_names):
        data.qpos[model.joint(name).qposadr[0]] = q[j]
    mujoco.mj_forward(model, data)
    leg = _geom_legs(model, robot)
    pairs = set()
    for c in data.contact[: data.ncon]:
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        if c.dist <= 0 and leg[g1] >= 0 and leg[g2] >= 0 and leg[g1] != leg[g2]:
            names = sorted((model.body(model.geom_bodyid[g1]).name,
                            model.body(model.geom_bodyid[g2]).name))
            pairs.add(f"{names[0]}/{names[1]}")
    return sorted(pairs)


def _geom_legs(model: mujoco.MjModel, robot: Robot) -> np.ndarray:
    """(ngeom,) the leg of each geom's body (-1: none), see :class:`MujocoModelInfo`."""
    names = [model.body(b).name for b in range(model.nbody)]
    joint_body = {model.joint(j).name: int(model.jnt_bodyid[j]) for j in range(model.njnt)}
    body_leg = _leg_bodies(robot, names, [int(p) for p in model.body_parentid], joint_body)
    return np.array([body_leg[int(b)] for b in model.geom_bodyid], dtype=np.int64)


def _add_payload(base: mujoco.MjsBody, payload: float, robot: Robot) -> None:
    """``payload`` kg at the base's CoM (``ipos`` unchanged), its isotropic inertia added
    to the base's (given as a full tensor or as principal moments; either way in a frame
    centred on the CoM, where an isotropic term adds to the diagonal)."""
    if not base.explicitinertial or base.mass <= 0:
        raise QuadretargetError(
            f"base link {robot.base_link!r} of {robot.name} has no inertial: cannot add a payload"
        )
    extra = payload_inertia(payload)
    full = np.array(base.fullinertia, dtype=float)
    if np.any(full):
        full[:3] += extra
        base.fullinertia = full
    else:
        base.inertia = np.asarray(base.inertia, dtype=float) + extra
    base.mass = float(base.mass) + payload


def _add_payload_body(base: mujoco.MjsBody, payload: float,
                      offset: tuple[float, float, float], robot: Robot) -> None:
    """``payload`` kg as a body welded to the base at its CoM + ``offset`` (base frame)."""
    if not base.explicitinertial or base.mass <= 0:
        raise QuadretargetError(
            f"base link {robot.base_link!r} of {robot.name} has no inertial: cannot add a payload"
        )
    body = base.add_body(name="payload", pos=np.asarray(base.ipos, float) + np.asarray(offset))
    body.explicitinertial = True
    body.ipos = [0.0, 0.0, 0.0]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.mass = payload
    body.inertia = [payload_inertia(payload)] * 3


def _add_floor(spec: mujoco.MjSpec, terrain: Terrain | None, **contact: Any) -> None:
    """The floor geom: the plane z = 0, or ``terrain``'s height field."""
    if terrain is None:
        spec.worldbody.add_geom(
            name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0, 0, 0.05],  # infinite for contact; drawn as a large checker plane
            **contact)
        return
    h = np.asarray(terrain.heights, dtype=float)
    lo, hi = float(h.min()), float(h.max())
    span = max(hi - lo, 1e-6)
    spec.add_hfield(name="terrain", nrow=h.shape[0], ncol=h.shape[1],
                    size=[terrain.half_size, terrain.half_size, span, terrain.depth],
                    userdata=((h - lo) / span).ravel().tolist())
    spec.worldbody.add_geom(name=FLOOR_NAME, type=mujoco.mjtGeom.mjGEOM_HFIELD,
                            hfieldname="terrain", pos=[0.0, 0.0, lo], **contact)


def _add_scene(spec: mujoco.MjSpec, mu: float, params: SimParams,
               terrain: Terrain | None = None) -> None:
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.35, 0.4, 0.45],
        rgb2=[0.55, 0.6, 0.65],
        width=256,
        height=256,
    )
    mat = spec.add_material(name="grid", texrepeat=[2, 2], texuniform=True, reflectance=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    _add_floor(spec, terrain, material="grid", contype=0, conaffinity=1,
               friction=[mu, params.torsional_friction, params.rolling_friction],
               solref=[params.contact_timeconst, params.contact_dampratio])
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.6, 0.75, 0.9],
        rgb2=[0.95, 0.97, 1.0],
        width=64,
        height=64,
    )
    spec.worldbody.add_light(
        pos=[0, 0, 4], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1088


def _model_info(model: mujoco.MjModel, robot: Robot, fixed: list[str],
                self_collision: bool = False, excluded: list[str] | None = None
                ) -> MujocoModelInfo:
    qpos_adr, dof_adr, act_ids = [], [], []
    for jname in robot.joint_names:
        j = model.joint(jname)
        qpos_adr.append(int(j.qposadr[0]))
        dof_adr.append(int(j.dofadr[0]))
        act_ids.append(model.actuator(f"motor_{jname}").id)
    foot_geoms = []
    for link in robot.foot_links:
        body = model.body(link).id
        spheres = [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == body and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        ]
        if len(spheres) != 1:
            raise QuadretargetError(
                f"foot link {link!r} of {robot.name} needs exactly one collision sphere"
                f" (found {len(spheres)})"
            )
        foot_geoms.append(spheres[0])
    return MujocoModelInfo(
        qpos_adr=np.array(qpos_adr),
        dof_adr=np.array(dof_adr),
        actuator_ids=np.array(act_ids),
        base_body=model.body(robot.base_link).id,
        foot_geoms=np.array(foot_geoms),
        floor_geom=model.geom(FLOOR_NAME).id,
        fixed_inertia=tuple(fixed),
        geom_leg=_geom_legs(model, robot),
        self_collision=bool(self_collision),
        excluded=tuple(excluded or ()),
    )
