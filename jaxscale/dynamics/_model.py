"""Models as users bring them: an MJCF or URDF file, a scene that includes the robot, meshes
not downloaded, a gripper beside the path's joints.

:func:`compile_model` turns any of these into the C model that :func:`~jaxscale.load_robot`
builds its inverse dynamics from, through MuJoCo's model editor (``mujoco.MjSpec``):

- **Missing asset files.** The dynamics need only each body's mass and inertia. A mesh whose
  file is missing is dropped with the geoms that use it when none of those geoms gives its body
  inertia (the body has an explicit ``<inertial>`` under ``inertiafromgeom="auto"``, or the
  compiler never takes inertia from geoms, or the geom has no mass); otherwise it is an error
  that names the body. Textures and skins with missing files are dropped (they are visual only).
  Where every file is present the model is MuJoCo's own, unchanged.
- **The path's joints** (``joints=``, by name, in the model's order). Every other joint is held
  at a fixed position (``hold=``, default: its reference position): it is welded into its
  body's frame, so its bodies' mass still counts, and what referred to it (actuators, tendons,
  equality constraints, sensors, keyframes) is removed.

It also reads what the model says of the limits (:class:`ModelInfo`, used by
:func:`jaxscale.model_limits`): joint ranges, velocity limits where the format has them (URDF
``<limit velocity>``), and generalised-force ranges from ``actuatorfrcrange`` (URDF ``effort``)
and from the actuators on each joint.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

_MODELS = pathlib.Path(__file__).parent / "models"
BUILTIN_MODELS = {"rp": "rp.xml", "panda7": "panda7.xml"}
"""The models shipped with the package, by the name :func:`load_robot` accepts."""
_ON_PATH = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def model_path(name: str) -> pathlib.Path:
    """Path of a built-in model's MJCF file (``jaxscale model NAME``).

    Args:
      name: a key of :data:`BUILTIN_MODELS` (``"rp"``, ``"panda7"``).
    Returns:
      the file's path inside the installed package.
    """
    if name not in BUILTIN_MODELS:
        raise ValueError(f"robot: unknown built-in model {name!r}; known: {sorted(BUILTIN_MODELS)}")
    return _MODELS / BUILTIN_MODELS[name]


@dataclasses.dataclass(frozen=True)
class ModelInfo:
    """What :func:`compile_model` read from the model beside its dynamics (hashable: a
    :class:`~jaxscale.Robot` meta field). Per-joint tuples follow the path's joints.

    joints: the path's joint names;
    held: (name, position) of each joint held fixed (None: a free or ball joint, held where
    the model places it); qd: the velocity limit per joint where the file gives one (URDF),
    else None; tau: the generalised-force range per joint read from the model, else None;
    tau_from: where each range came from ("" for none); dropped: asset files that were missing and left out.
    """

    joints: tuple[str, ...]
    held: tuple[tuple[str, float | None], ...] = ()
    qd: tuple[float | None, ...] = ()
    tau: tuple[tuple[float, float] | None, ...] = ()
    tau_from: tuple[str, ...] = ()
    dropped: tuple[str, ...] = ()


def _spec(src: str) -> tuple[mujoco.MjSpec, str, pathlib.Path | None]:
    """(spec, name for messages, file) from a built-in name, an XML string or a file."""
    if src in BUILTIN_MODELS:
        path = model_path(src)
    elif src.lstrip().startswith("<"):
        try:
            return mujoco.MjSpec.from_string(src), "<xml>", None
        except ValueError as err:
            raise ValueError(f"robot: the XML does not parse: {_clean(err)}") from err
    else:
        path = pathlib.Path(src)
        if path.is_dir():
            raise ValueError(f"robot: {src!r} is a folder; give the robot's MJCF or URDF file in it")
        if not path.is_file():
            raise ValueError(f"robot: no such MJCF/URDF file or built-in model {src!r} "
                             f"(built-in: {', '.join(sorted(BUILTIN_MODELS))})")
    try:
        return mujoco.MjSpec.from_file(str(path)), str(src), path
    except ValueError as err:
        raise ValueError(f"robot: {src} does not parse: {_clean(err)}") from err


def _clean(err: Exception) -> str:
    return str(err).strip().removeprefix("Error: ").replace("\n", " ")


def _asset_present(spec: mujoco.MjSpec, file: str, folder: str) -> bool:
    """Whether MuJoCo will find an asset file: as given, or its base name (``strippath``, the
    URDF habit of ``package://`` names), under ``modelfiledir``/``folder`` or absolute."""
    if not file:
        return True
    base = pathlib.Path(spec.modelfiledir or ".")
    folder_path = pathlib.Path(folder) if folder else pathlib.Path()
    root = folder_path if folder_path.is_absolute() else base / folder_path
    names = {file, os.path.basename(file.removeprefix("package://"))}
    for name in names:
        p = pathlib.Path(name)
        if (p if p.is_absolute() else root / p).is_file():
            return True
    return False


def _gives_inertia(spec: mujoco.MjSpec, geom) -> bool:
    """Whether a geom's mass and inertia enter its body's (MuJoCo's ``inertiafromgeom``)."""
    mode = spec.compiler.inertiafromgeom
    if mode == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE:
        return False
    body = geom.parent
    if mode == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and body.explicitinertial:
        return False
    lo, hi = spec.compiler.inertiagrouprange
    if not lo <= geom.group <= hi:
        return False
    return (geom.mass > 0) if not np.isnan(geom.mass) else (geom.density > 0)


def _drop_missing_assets(spec: mujoco.MjSpec, name: str) -> list[str]:
    """Remove meshes (with their geoms), textures and skins whose files are missing; returns
    the files left out. Raises where a missing mesh would give a body its inertia."""
    dropped: list[str] = []
    for mesh in list(spec.meshes):
        if not mesh.file or _asset_present(spec, mesh.file, spec.meshdir):
            continue
        users = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname == mesh.name]
        needed = [g for g in users if _gives_inertia(spec, g)]
        if needed:
            body = needed[0].parent.name or "(unnamed)"
            raise ValueError(
                f"robot: {name}: body {body!r} takes its mass and inertia from mesh {mesh.name!r}, whose file "
                f"{mesh.file!r} is missing (looked in {pathlib.Path(spec.modelfiledir or '.') / spec.meshdir}); "
                "the dynamics need only the inertia: give the body an <inertial> element, or download the mesh")
        for g in users:
            spec.delete(g)
        spec.delete(mesh)
        dropped.append(mesh.file)
    gone = set()
    for tex in list(spec.textures):
        if tex.file and not _asset_present(spec, tex.file, spec.texturedir):
            gone.add(tex.name)
            dropped.append(tex.file)
            spec.delete(tex)
    if gone:
        for mat in spec.materials:
            mat.textures = ["" if t in gone else t for t in mat.textures]
    for skin in list(spec.skins):
        if skin.file and not _asset_present(spec, skin.file, spec.meshdir):
            dropped.append(skin.file)
            spec.delete(skin)
    if dropped:  # contact pairs and exclusions may name the dropped geoms; contacts are off anyway
        for el in [*spec.pairs, *spec.excludes]:
            spec.delete(el)
    return dropped


def _compile(spec: mujoco.MjSpec, name: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as err:
        raise ValueError(f"robot: {name} does not compile: {_clean(err)}") from err


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _hold(spec: mujoco.MjSpec, m: mujoco.MjModel, name: str, keep: list[str], hold: dict[str, float]):
    """Weld every joint not in ``keep`` into its body at its held position and remove what
    referred to it. Returns (name, position) of the held joints."""
    held = [j for j in range(m.njnt) if m.joint(j).name not in keep]
    gone = set(held)
    for j in held:
        body = int(m.jnt_bodyid[j])
        mixed = [m.joint(k).name for k in range(m.njnt) if m.jnt_bodyid[k] == body and k not in gone]
        if mixed:
            raise ValueError(f"joints: joint {m.joint(j).name!r} shares body {m.body(body).name!r} with the path's "
                             f"joint(s) {mixed}; hold all of that body's joints or none")
    out = []
    for body in sorted({int(m.jnt_bodyid[j]) for j in held}):
        sb = spec.bodies[body]  # spec.bodies lists the bodies in the compiled model's order
        if sb.frame is not None:
            raise ValueError(f"joints: cannot hold the joints of body {m.body(body).name!r}: it is placed in a <frame>")
        pos, quat = np.array(m.body_pos[body], float), np.array(m.body_quat[body], float)
        for j in (k for k in range(m.njnt) if m.jnt_bodyid[k] == body):  # in the order MuJoCo applies them
            jname = m.joint(j).name or f"(joint {j})"
            typ, adr = int(m.jnt_type[j]), int(m.jnt_qposadr[j])
            if typ not in _ON_PATH:
                if jname in hold:
                    raise ValueError(f"hold: {jname!r} is a free or ball joint; it can only be held where the model "
                                     "places it")
                out.append((jname, None))
                continue
            value = float(hold.get(jname, m.qpos0[adr]))
            if not np.isfinite(value):
                raise ValueError(f"hold: {jname!r} must be finite, got {value}")
            out.append((jname, value))
            d = value - float(m.qpos0[adr])
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, quat)
            rot = rot.reshape(3, 3)
            axis = np.array(m.jnt_axis[j], float)
            if typ == int(mujoco.mjtJoint.mjJNT_SLIDE):
                pos = pos + rot @ (axis * d)
            else:  # a rotation by d about the axis through the anchor p: pos += R (p − Rot p)
                q = np.array([np.cos(d / 2), *(np.sin(d / 2) * axis)])
                r = np.zeros(9)
                mujoco.mju_quat2Mat(r, q)
                p = np.array(m.jnt_pos[j], float)
                pos = pos + rot @ (p - r.reshape(3, 3) @ p)
                quat = _quat_mul(quat, q)
        sb.pos, sb.quat = pos, quat / np.linalg.norm(quat)
        sb.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
    # what refers to a held joint goes with it (ids are the compiled model's, in declaration order)
    jnt = int(mujoco.mjtObj.mjOBJ_JOINT)
    tendons = {t for t in range(m.ntendon)
               for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])
               if m.wrap_type[w] == int(mujoco.mjtWrap.mjWRAP_JOINT) and m.wrap_objid[w] in gone}
    acts = [a for a in range(m.nu) if (m.actuator_trntype[a] in (int(mujoco.mjtTrn.mjTRN_JOINT),
                                                                int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
                                       and m.actuator_trnid[a, 0] in gone)
            or (m.actuator_trntype[a] == int(mujoco.mjtTrn.mjTRN_TENDON) and m.actuator_trnid[a, 0] in tendons)]
    eqs = [e for e in range(m.neq) if m.eq_type[e] == int(mujoco.mjtEq.mjEQ_JOINT)
           and (m.eq_obj1id[e] in gone or m.eq_obj2id[e] in gone)]
    eqs += [e for e in range(m.neq) if m.eq_type[e] == int(mujoco.mjtEq.mjEQ_TENDON)
            and (m.eq_obj1id[e] in tendons or m.eq_obj2id[e] in tendons)]
    sensors = [s for s in range(m.nsensor) if (m.sensor_objtype[s] == jnt and m.sensor_objid[s] in gone)
               or (m.sensor_objtype[s] == int(mujoco.mjtObj.mjOBJ_TENDON) and m.sensor_objid[s] in tendons)
               or (m.sensor_objtype[s] == int(mujoco.mjtObj.mjOBJ_ACTUATOR) and m.sensor_objid[s] in acts)]
    for items, ids in ((spec.sensors, sensors), (spec.actuators, acts), (spec.equalities, eqs),
                       (spec.tendons, sorted(tendons))):
        victims = [items[i] for i in sorted(set(ids))]
        for el in victims:
            spec.delete(el)
    for el in list(spec.keys):  # keyframes have the old qpos size
        spec.delete(el)
    victims = [spec.joints[j] for j in held]
    for el in victims:
        spec.delete(el)
    return tuple(out)


def _urdf_velocity(path: pathlib.Path | None) -> dict[str, float]:
    """{joint: velocity limit} from a URDF's ``<limit velocity=...>`` (MuJoCo does not keep it)."""
    if path is None:
        return {}
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return {}
    if root.tag != "robot":
        return {}
    out = {}
    for joint in root.iter("joint"):
        lim = joint.find("limit")
        try:
            v = float(lim.get("velocity")) if lim is not None and lim.get("velocity") is not None else None
        except ValueError:
            v = None
        if v is not None and v > 0 and np.isfinite(v):
            out[joint.get("name")] = v
    return out


def _force_ranges(m: mujoco.MjModel) -> tuple[tuple, tuple]:
    """Per dof: the generalised-force range the model's actuators can apply, and from what.

    A joint's ``actuatorfrcrange`` (URDF ``effort``) bounds the net actuator force at it; an
    actuator on the joint contributes gear × forcerange, or for a motor (fixed gain, no bias)
    gear × gain × ctrlrange; several actuators add. Where an actuator's force is unbounded the
    joint's range comes from ``actuatorfrcrange`` alone, if any."""
    ranges, froms = [], []
    for j in range(m.njnt):
        lo, hi, src, bounded = 0.0, 0.0, [], True
        acts = [a for a in range(m.nu) if m.actuator_trntype[a] == int(mujoco.mjtTrn.mjTRN_JOINT)
                and m.actuator_trnid[a, 0] == j]
        for a in acts:
            g = float(m.actuator_gear[a, 0])
            if m.actuator_forcelimited[a]:
                f = g * np.asarray(m.actuator_forcerange[a], float)
                src.append("actuator forcerange × gear")
            elif (m.actuator_ctrllimited[a] and m.actuator_gaintype[a] == int(mujoco.mjtGain.mjGAIN_FIXED)
                  and m.actuator_biastype[a] == int(mujoco.mjtBias.mjBIAS_NONE)
                  and m.actuator_dyntype[a] == int(mujoco.mjtDyn.mjDYN_NONE)):
                f = g * float(m.actuator_gainprm[a, 0]) * np.asarray(m.actuator_ctrlrange[a], float)
                src.append("motor ctrlrange × gain × gear")
            else:
                bounded = False
                continue
            lo, hi = lo + float(np.min(f)), hi + float(np.max(f))
        rng = (lo, hi) if acts and bounded else None
        if m.jnt_actfrclimited[j]:
            a_lo, a_hi = (float(x) for x in m.jnt_actfrcrange[j])
            rng = (a_lo, a_hi) if rng is None else (max(rng[0], a_lo), min(rng[1], a_hi))
            src = [*src, "actuatorfrcrange"] if acts and bounded else ["actuatorfrcrange"]
        ranges.append(rng)
        froms.append(" ∩ ".join(sorted(set(src))) if rng is not None else "")
    return tuple(ranges), tuple(froms)


def compile_model(src: str | pathlib.Path, *, joints=None, hold=None) -> tuple[mujoco.MjModel, ModelInfo]:
    """The C model of a robot as found, and what it says of its limits.

    Args:
      src: a built-in name (``"rp"``, ``"panda7"``), an MJCF or URDF file (a scene that
        includes the robot is fine), or an MJCF string.
      joints: names of the joints on the path, in the model's order (None: every joint).
      hold: {joint name: position} of joints not on the path (default: each one's reference
        position, ``qpos0``).
    Returns:
      (MjModel, :class:`ModelInfo`); errors are ``ValueError`` naming ``robot``, ``joints`` or
      ``hold``.
    """
    spec, name, path = _spec(str(src))
    dropped = _drop_missing_assets(spec, name)
    m = _compile(spec, name)
    names = [m.joint(j).name for j in range(m.njnt)]
    hold = dict(hold or {})
    if joints is None:
        if hold:
            raise ValueError("hold: only joints not on the path are held; give joints=[...] as well")
        keep, held = names, ()
    else:
        keep = [str(j) for j in joints]
        unknown = [j for j in keep if j not in names]
        if unknown:
            raise ValueError(f"joints: {unknown} not in the model; its joints: {names}")
        if len(set(keep)) != len(keep):
            raise ValueError(f"joints: a joint is named twice in {keep}")
        order = [n for n in names if n in keep]
        if order != keep:
            raise ValueError(f"joints: give them in the model's order, {order}")
        bad = [h for h in hold if h in keep or h not in names]
        if bad:
            raise ValueError(f"hold: {bad} are not joints of the model off the path; those are "
                             f"{[n for n in names if n not in keep]}")
        held = _hold(spec, m, name, keep, hold) if len(keep) < len(names) else ()
        if held:
            m = _compile(spec, name)
    bad = [m.joint(j).name or f"#{j}" for j in range(m.njnt) if int(m.jnt_type[j]) not in _ON_PATH]
    if bad:
        raise ValueError(f"robot: {name}: joint(s) {bad} are free or ball joints; only hinge and slide joints can "
                         "be on the path (fixed-base arms; joints=[...] holds the others)")
    vel = _urdf_velocity(path)
    tau, tau_from = _force_ranges(m)
    final = tuple(m.joint(j).name for j in range(m.njnt))
    info = ModelInfo(final, held, tuple(vel.get(n) for n in final), tau, tau_from, tuple(dropped))
    return m, info
