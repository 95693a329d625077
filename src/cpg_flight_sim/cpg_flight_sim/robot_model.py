"""The vehicle as a URDF and its forward kinematics: a pure function of the VehicleConfig.

Frames are REP-103: ``base_link`` is body FLU at the c.g. The simulator's core works in
FRD (docs/frames.md); each link frame here is its FRD frame conjugated by
``F = diag(1, -1, -1)`` (``R_flu = F R_frd F``), and the left wing's by the mirror
``M = diag(1, -1, 1)`` as well, so every joint is an ordinary right-handed revolute joint
whose angle is the simulator's joint angle with the same name:

========================  ============================  =================  ===============
joint                     parent -> child               axis (right)       axis (left)
========================  ============================  =================  ===============
``*_wing_root`` (fixed)   base_link -> *_stroke_plane   origin d (FLU), rpy (0, -Theta_s, 0)
``*_lead_lag``  psi       *_stroke_plane -> *_lead_lag  (0, 0, 1)          (0, 0, -1)
``*_flap``      phi       *_lead_lag -> *_flap_link     (-1, 0, 0)         (1, 0, 0)
``*_pitch``     theta     *_flap_link -> *_wing         (0, -1, 0)         (0, -1, 0)
``*_wing_fold`` f         *_flap_link -> *_wing_fold    (-1, 0, 0)         (1, 0, 0)
``*_outer_pitch``         *_wing_fold -> *_wing_outer   (0, -1, 0), mimics ``*_pitch``
========================  ============================  =================  ===============

(The fold joints only with the two-segment wing, its origin at r_1 along the span.)
These follow from ``T_bw = Rot_y(Theta_s) Rot_z(-psi) Rot_x(-phi)`` and the chord frame
``Rot_y(theta)`` (FRD): ``F Rot_y(a) F = Rot_y(-a)``, ``F Rot_z(a) F = Rot_z(-a)``,
``F Rot_x(a) F = Rot_x(a)``; the mirror flips the x and z rotations. So phi > 0 raises
both tips, psi > 0 moves both forward, theta > 0 raises both leading edges, as in the
simulator. In a wing link, x points to the leading edge, the span runs along -y (right
wing) or +y (left wing), z is up at zero angles.

Geometry as flown: the wing roots at ``wing.root_offset_m``, the stroke plane at
``wing.stroke_plane_angle_rad``, one thin box per blade element (its radius, chord
c(r) and width; the pitch axis at ``aero.x0_hat`` of the chord from the leading edge),
outer elements of the two-segment wing on the outer link. The body is given by its mass
and inertia only; its visual is a placeholder cylinder along x whose radius is the root
offset's lateral distance, so the roots sit on its surface.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Sequence, Tuple
import xml.etree.ElementTree as ET

import numpy as np
from scipy.spatial.transform import Rotation

from .params import JOINT_NAMES, JOINT_NAMES_TWO_SEGMENT, VehicleConfig

__all__ = ['Joint', 'RobotModel', 'robot_model', 'vehicle_urdf', 'parse_urdf',
           'joint_positions_by_name', 'BASE_LINK', 'WING_LINKS']

BASE_LINK = 'base_link'
#: The chord link of each wing (the one the aerodynamic force arrows hang on).
WING_LINKS = ('right_wing', 'left_wing')
WING_THICKNESS_M = 0.002


@dataclass(frozen=True)
class Joint:
    """One URDF joint: origin (xyz [m], rpy [rad]) in the parent link, axis in the child."""

    name: str
    kind: str                      # 'fixed' or 'revolute'
    parent: str
    child: str
    xyz: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: Tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0
    mimic: Optional[str] = None


def _rpy_matrix(rpy) -> np.ndarray:
    """URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return Rotation.from_euler('ZYX', [rpy[2], rpy[1], rpy[0]]).as_matrix()


def _qmul(a, b):
    """Hamilton product of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def _axis_angle(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    return Rotation.from_rotvec(a / np.linalg.norm(a) * angle).as_matrix()


@dataclass(frozen=True)
class RobotModel:
    """Links with visuals, joints in tree order (each parent before its children)."""

    name: str
    base_link: str
    joints: Tuple[Joint, ...]
    visuals: Dict[str, Tuple[Tuple[str, Tuple[float, ...], Tuple[float, ...], Tuple[float, ...]],
                             ...]]
    mass_kg: float
    inertia_flu: Tuple[Tuple[float, float, float], ...]
    _quat_cache: Optional[list] = field(default=None, compare=False, repr=False)

    @property
    def links(self) -> List[str]:
        return [self.base_link] + [j.child for j in self.joints]

    @property
    def actuated_joints(self) -> List[str]:
        """Revolute joints that are not mimics: the joints of joint_commands."""
        return [j.name for j in self.joints if j.kind == 'revolute' and j.mimic is None]

    def joint_transforms(self, positions: Dict[str, float]
                         ) -> List[Tuple[str, str, np.ndarray, np.ndarray]]:
        """(parent, child, translation (3,), rotation (3, 3)) of each joint at the given
        angles [rad] by name (missing ones 0; mimic joints follow their joint): the child
        link's frame in the parent's, what /tf carries."""
        out = []
        for j in self.joints:
            r = _rpy_matrix(j.rpy)
            if j.kind == 'revolute':
                q = float(positions.get(j.mimic or j.name, 0.0))
                r = r @ _axis_angle(j.axis, q)
            out.append((j.parent, j.child, np.asarray(j.xyz, dtype=float), r))
        return out

    def joint_transforms_quat(self, positions: Dict[str, float]
                              ) -> List[Tuple[str, str, Tuple[float, float, float],
                                              Tuple[float, float, float, float]]]:
        """As :meth:`joint_transforms`, the rotation as a unit quaternion (x, y, z, w), in
        plain floats (no matrix per joint: this runs at the /tf rate in the simulator)."""
        if self._quat_cache is None:
            object.__setattr__(self, '_quat_cache', [
                (j, tuple(Rotation.from_euler('ZYX', [j.rpy[2], j.rpy[1], j.rpy[0]]).as_quat()),
                 tuple(np.asarray(j.axis, float) / np.linalg.norm(j.axis)))
                for j in self.joints])
        out = []
        for j, q0, ax in self._quat_cache:
            q = q0
            if j.kind == 'revolute':
                h = 0.5 * float(positions.get(j.mimic or j.name, 0.0))
                s_, c_ = math.sin(h), math.cos(h)
                q = _qmul(q0, (ax[0] * s_, ax[1] * s_, ax[2] * s_, c_))
            out.append((j.parent, j.child, j.xyz, q))
        return out

    def link_poses(self, positions: Dict[str, float]
                   ) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
        """Pose (p, R) of every link in base_link (FLU) at the given joint angles."""
        poses = {self.base_link: (np.zeros(3), np.eye(3))}
        for parent, child, t, r in self.joint_transforms(positions):
            p0, r0 = poses[parent]
            poses[child] = (p0 + r0 @ t, r0 @ r)
        return poses


def _visual_strips(cfg: VehicleConfig, side: int):
    """Box visuals (link, xyz, size) of the blade elements of one wing; side +1 right,
    -1 left (span along -y for the right wing, +y for the left)."""
    w = cfg.vehicle.wing
    x0 = cfg.vehicle.aero.x0_hat
    r, c, dr = w.element_geometry()
    name = 'right' if side > 0 else 'left'
    inner, outer = [], []
    for ri, ci, di in zip(r, c, dr):
        if w.two_segment and ri > w.fold_joint_radius_m:
            along = ri - w.fold_joint_radius_m
            target = outer
        else:
            along = ri
            target = inner
        target.append((float(ci * (x0 - 0.5)), float(-side * along), 0.0,
                       float(ci), float(di), WING_THICKNESS_M))
    out = {f'{name}_wing': tuple(('box', v[:3], (0.0, 0.0, 0.0), v[3:]) for v in inner)}
    if w.two_segment:
        out[f'{name}_wing_outer'] = tuple(('box', v[:3], (0.0, 0.0, 0.0), v[3:])
                                          for v in outer)
    return out


def robot_model(cfg: VehicleConfig, base_link: str = BASE_LINK) -> RobotModel:
    """The vehicle's kinematic tree and visuals from its configuration (see module doc);
    ``base_link``: the name of the body link (the simulator's ``body_frame_id``)."""
    w = cfg.vehicle.wing
    lim = cfg.joints
    d = np.asarray(w.root_offset_m, dtype=float)        # right root, FRD
    joints: List[Joint] = []
    kinds = {'lead_lag': lim.lead_lag_rad, 'flap': lim.flap_rad, 'pitch': lim.pitch_rad,
             'wing_fold': lim.wing_fold_rad}
    for side, name in ((1, 'right'), (-1, 'left')):
        root = (float(d[0]), float(-side * d[1]), float(-d[2]))   # FLU (left: mirrored)
        sp, ll, fl = f'{name}_stroke_plane', f'{name}_lead_lag', f'{name}_flap_link'
        joints.append(Joint(f'{name}_wing_root', 'fixed', base_link, sp, xyz=root,
                            rpy=(0.0, -w.stroke_plane_angle_rad, 0.0)))
        joints.append(Joint(f'{name}_lead_lag', 'revolute', sp, ll,
                            axis=(0.0, 0.0, float(side)), lower=kinds['lead_lag'][0],
                            upper=kinds['lead_lag'][1]))
        joints.append(Joint(f'{name}_flap', 'revolute', ll, fl, axis=(float(-side), 0.0, 0.0),
                            lower=kinds['flap'][0], upper=kinds['flap'][1]))
        joints.append(Joint(f'{name}_pitch', 'revolute', fl, f'{name}_wing',
                            axis=(0.0, -1.0, 0.0), lower=kinds['pitch'][0],
                            upper=kinds['pitch'][1]))
        if w.two_segment:
            joints.append(Joint(f'{name}_wing_fold', 'revolute', fl, f'{name}_wing_fold',
                                xyz=(0.0, float(-side * w.fold_joint_radius_m), 0.0),
                                axis=(float(-side), 0.0, 0.0), lower=kinds['wing_fold'][0],
                                upper=kinds['wing_fold'][1]))
            joints.append(Joint(f'{name}_outer_pitch', 'revolute', f'{name}_wing_fold',
                                f'{name}_wing_outer', axis=(0.0, -1.0, 0.0),
                                lower=kinds['pitch'][0], upper=kinds['pitch'][1],
                                mimic=f'{name}_pitch'))
    visuals = {}
    radius = max(abs(float(d[1])), 0.005)
    length = max(0.5 * w.span_m, 4.0 * radius)
    visuals[base_link] = (('cylinder', (0.0, 0.0, 0.0), (0.0, math.pi / 2, 0.0),
                           (radius, length)),)
    for side in (1, -1):
        visuals.update(_visual_strips(cfg, side))
    flip = np.diag([1.0, -1.0, -1.0])
    inertia = flip @ cfg.vehicle.inertia @ flip
    return RobotModel(name='cpg_flapping_wing', base_link=base_link, joints=tuple(joints),
                      visuals=visuals,
                      mass_kg=float(cfg.vehicle.mass_kg),
                      inertia_flu=tuple(tuple(float(v) for v in row) for row in inertia))


def _fmt(values: Sequence[float]) -> str:
    return ' '.join(f'{float(v):.12g}' for v in values)


def vehicle_urdf(cfg: VehicleConfig, base_link: str = BASE_LINK) -> str:
    """The URDF text of the vehicle of ``cfg`` (what ``robot_description`` carries)."""
    m = robot_model(cfg, base_link)
    robot = ET.Element('robot', name=m.name)
    colors = {BASE_LINK: ('body', '0.35 0.35 0.4 1'), 'right': ('right_wing', '0.85 0.2 0.2 0.85'),
              'left': ('left_wing', '0.2 0.45 0.85 0.85')}
    for key, (cname, rgba) in colors.items():
        mat = ET.SubElement(robot, 'material', name=cname)
        ET.SubElement(mat, 'color', rgba=rgba)
    for link in m.links:
        el = ET.SubElement(robot, 'link', name=link)
        if link == m.base_link:
            inertial = ET.SubElement(el, 'inertial')
            ET.SubElement(inertial, 'origin', xyz='0 0 0', rpy='0 0 0')
            ET.SubElement(inertial, 'mass', value=f'{m.mass_kg:.12g}')
            i = m.inertia_flu
            ET.SubElement(inertial, 'inertia', ixx=f'{i[0][0]:.12g}', ixy=f'{i[0][1]:.12g}',
                          ixz=f'{i[0][2]:.12g}', iyy=f'{i[1][1]:.12g}', iyz=f'{i[1][2]:.12g}',
                          izz=f'{i[2][2]:.12g}')
        material = (colors[BASE_LINK][0] if link == m.base_link
                    else colors['right' if link.startswith('right') else 'left'][0])
        for shape, xyz, rpy, size in m.visuals.get(link, ()):
            vis = ET.SubElement(el, 'visual')
            ET.SubElement(vis, 'origin', xyz=_fmt(xyz), rpy=_fmt(rpy))
            geo = ET.SubElement(vis, 'geometry')
            if shape == 'box':
                ET.SubElement(geo, 'box', size=_fmt(size))
            else:
                ET.SubElement(geo, 'cylinder', radius=f'{size[0]:.12g}', length=f'{size[1]:.12g}')
            ET.SubElement(vis, 'material', name=material)
    for j in m.joints:
        el = ET.SubElement(robot, 'joint', name=j.name, type=j.kind)
        ET.SubElement(el, 'parent', link=j.parent)
        ET.SubElement(el, 'child', link=j.child)
        ET.SubElement(el, 'origin', xyz=_fmt(j.xyz), rpy=_fmt(j.rpy))
        if j.kind == 'revolute':
            ET.SubElement(el, 'axis', xyz=_fmt(j.axis))
            # effort/velocity are required by the URDF schema; the simulator has no torque
            # or rate limits on the joints (the optional servo model aside), so they are
            # nominal.
            ET.SubElement(el, 'limit', lower=f'{j.lower:.12g}', upper=f'{j.upper:.12g}',
                          effort='1', velocity='1000')
            if j.mimic:
                ET.SubElement(el, 'mimic', joint=j.mimic, multiplier='1', offset='0')
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


def _floats(text: Optional[str], n: int, default: float = 0.0) -> Tuple[float, ...]:
    if text is None:
        return (default,) * n
    vals = tuple(float(v) for v in text.split())
    if len(vals) != n:
        raise ValueError(f'expected {n} numbers, got {text!r}')
    return vals


def parse_urdf(text: str) -> RobotModel:
    """Read a URDF (as :func:`vehicle_urdf` writes it, or any with box/cylinder visuals)
    back into a :class:`RobotModel`; joints ordered parents first. Raises ValueError on
    a tree that is not one (a link with two parents, a cycle, a joint to nowhere)."""
    root = ET.fromstring(text)
    if root.tag != 'robot':
        raise ValueError(f'root element is <{root.tag}>, not <robot>')
    links = [el.get('name') for el in root.findall('link')]
    joints = []
    for el in root.findall('joint'):
        origin = el.find('origin')
        axis = el.find('axis')
        limit = el.find('limit')
        mimic = el.find('mimic')
        kind = el.get('type')
        joints.append(Joint(
            name=el.get('name'), kind='fixed' if kind == 'fixed' else 'revolute',
            parent=el.find('parent').get('link'), child=el.find('child').get('link'),
            xyz=_floats(origin.get('xyz') if origin is not None else None, 3),
            rpy=_floats(origin.get('rpy') if origin is not None else None, 3),
            axis=_floats(axis.get('xyz') if axis is not None else '1 0 0', 3),
            lower=float(limit.get('lower', 0.0)) if limit is not None else 0.0,
            upper=float(limit.get('upper', 0.0)) if limit is not None else 0.0,
            mimic=mimic.get('joint') if mimic is not None else None))
    children = [j.child for j in joints]
    if len(set(children)) != len(children):
        raise ValueError('a link has more than one parent joint')
    roots = [n for n in links if n not in children]
    if len(roots) != 1:
        raise ValueError(f'the URDF must have one root link, found {roots}')
    ordered, known = [], {roots[0]}
    pending = list(joints)
    while pending:
        ready = [j for j in pending if j.parent in known]
        if not ready:
            raise ValueError(f'joints {[j.name for j in pending]} do not connect to the tree')
        for j in ready:
            ordered.append(j)
            known.add(j.child)
            pending.remove(j)
    visuals = {}
    for el in root.findall('link'):
        vs = []
        for vis in el.findall('visual'):
            origin = vis.find('origin')
            xyz = _floats(origin.get('xyz') if origin is not None else None, 3)
            rpy = _floats(origin.get('rpy') if origin is not None else None, 3)
            geo = vis.find('geometry')
            box, cyl = geo.find('box'), geo.find('cylinder')
            if box is not None:
                vs.append(('box', xyz, rpy, _floats(box.get('size'), 3)))
            elif cyl is not None:
                vs.append(('cylinder', xyz, rpy, (float(cyl.get('radius')),
                                                  float(cyl.get('length')))))
        if vs:
            visuals[el.get('name')] = tuple(vs)
    mass, inertia = 0.0, ((0.0,) * 3,) * 3
    base = root.find(f"link[@name='{roots[0]}']/inertial")
    if base is not None:
        mass = float(base.find('mass').get('value'))
        i = base.find('inertia')
        g = {k: float(i.get(k, 0.0)) for k in ('ixx', 'ixy', 'ixz', 'iyy', 'iyz', 'izz')}
        inertia = ((g['ixx'], g['ixy'], g['ixz']), (g['ixy'], g['iyy'], g['iyz']),
                   (g['ixz'], g['iyz'], g['izz']))
    return RobotModel(name=root.get('name', ''), base_link=roots[0], joints=tuple(ordered),
                      visuals=visuals,
                      mass_kg=mass, inertia_flu=inertia)


def joint_positions_by_name(joints: np.ndarray, two_segment: bool) -> Dict[str, float]:
    """The simulator's joint vector (8,) (docs/architecture.md order, fold last) by name."""
    names = JOINT_NAMES_TWO_SEGMENT if two_segment else JOINT_NAMES
    j = np.asarray(joints, dtype=float)
    return {n: float(j[i]) for i, n in enumerate(names)}
