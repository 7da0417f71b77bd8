"""The robot's MuJoCo geoms as Meshcat objects, and their world poses from MuJoCo states.

An MJCF text (``EpisodeRecord.model_xml``) is compiled with mujoco; every visible geom of the
robot (not the world body's, not mocap bodies' such as the pedestrian proxies) becomes one
Meshcat object under its body, with the model's colour. Body world poses for a sequence of
``qpos`` come from ``mj_kinematics``, so the picture is exactly the simulated configuration.

Example:
    >>> xml = '''<mujoco><worldbody><body name="b"><freejoint/>
    ...   <geom type="box" size=".1 .2 .3" rgba="1 0 0 1"/></body></worldbody></mujoco>'''
    >>> robot = RobotModel.from_xml(xml)
    >>> [g.kind for g in robot.geoms]
    ['box']
    >>> robot.body_poses(robot.reference_qpos()[None]).shape
    (1, 2, 7)
"""

from __future__ import annotations

from dataclasses import dataclass

import meshcat.geometry as mg
import mujoco
import numpy as np

# MuJoCo hides geom groups >= 3 in its own viewer by default (collision-only geoms); so do we.
VISIBLE_GROUPS = 3

_KINDS = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}


@dataclass(frozen=True)
class GeomSpec:
    """One robot geom: its shape, colour and pose in its body's frame."""

    name: str  # unique Meshcat-safe name (the MJCF name, or geom<i>)
    geom_id: int
    body: str  # Meshcat-safe body name
    body_id: int
    kind: str  # box | sphere | capsule | cylinder | ellipsoid | mesh
    size: tuple[float, float, float]  # MuJoCo geom_size
    rgba: tuple[float, float, float, float]
    local: np.ndarray  # (4, 4) geom pose in the body frame


def _safe(name: str, fallback: str) -> str:
    """Meshcat paths split on '/', so names keep only path-safe characters."""
    cleaned = "".join(c if c.isalnum() or c in "_-." else "_" for c in name)
    return cleaned or fallback


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) of unit quaternions (..., 4) in MuJoCo's w, x, y, z order."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty(q.shape[:-1] + (3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - w * z)
    r[..., 0, 2] = 2 * (x * z + w * y)
    r[..., 1, 0] = 2 * (x * y + w * z)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - w * x)
    r[..., 2, 0] = 2 * (x * z - w * y)
    r[..., 2, 1] = 2 * (y * z + w * x)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def pose_matrix(pos: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_wxyz_to_matrix(quat_wxyz)
    m[:3, 3] = pos
    return m


# Three.js cylinders run along their local y axis; MuJoCo's along z: turn y onto z.
Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def capsule_mesh(radius: float, half_length: float, segments: int = 24, rings: int = 6):
    """A closed capsule along z as (vertices, faces): a lathe of two hemispheres and a tube."""
    profile = []  # (r, z) from the bottom pole to the top pole
    for i in range(rings + 1):
        a = -np.pi / 2 + (np.pi / 2) * i / rings
        profile.append((radius * np.cos(a), -half_length + radius * np.sin(a)))
    for i in range(rings + 1):
        a = (np.pi / 2) * i / rings
        profile.append((radius * np.cos(a), half_length + radius * np.sin(a)))
    prof = np.array(profile)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    verts = np.stack(
        [
            np.outer(prof[:, 0], np.cos(phi)).ravel(),
            np.outer(prof[:, 0], np.sin(phi)).ravel(),
            np.repeat(prof[:, 1], segments),
        ],
        axis=1,
    )
    faces = []
    for i in range(len(prof) - 1):
        for j in range(segments):
            a = i * segments + j
            b = i * segments + (j + 1) % segments
            c = (i + 1) * segments + j
            d = (i + 1) * segments + (j + 1) % segments
            faces.append((a, b, d))
            faces.append((a, d, c))
    return verts.astype(np.float32), np.array(faces, dtype=np.uint32)


def rgba_to_hex(rgba) -> int:
    r, g, b = (int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


class RobotModel:
    """A compiled MJCF robot: its visible geoms and body poses for any ``qpos``."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self._data = mujoco.MjData(model)
        self.bodies = self._robot_bodies()
        self.body_names = {
            b: _safe(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "", f"body{b}")
            for b in range(model.nbody)
        }
        self.geoms = self._visible_geoms()

    @staticmethod
    def from_xml(xml: str) -> RobotModel:
        """Compile MJCF text (no includes of external files, as stored in episode.npz)."""
        return RobotModel(mujoco.MjModel.from_xml_string(xml))

    def _robot_bodies(self) -> list[int]:
        """Bodies of the robot: everything but the world body and mocap subtrees."""
        m = self.model
        keep = []
        for b in range(1, m.nbody):
            root, skip = b, False
            while root != 0:
                if m.body_mocapid[root] >= 0:
                    skip = True
                    break
                root = m.body_parentid[root]
            if not skip:
                keep.append(b)
        return keep

    def _visible_geoms(self) -> list[GeomSpec]:
        m = self.model
        bodies = set(self.bodies)
        specs, used = [], set()
        for g in range(m.ngeom):
            body = int(m.geom_bodyid[g])
            kind = _KINDS.get(int(m.geom_type[g]))
            rgba = m.geom_rgba[g].copy()
            if m.geom_matid[g] >= 0:
                rgba = m.mat_rgba[m.geom_matid[g]].copy()
            if (
                body not in bodies
                or kind is None
                or m.geom_group[g] >= VISIBLE_GROUPS
                or rgba[3] <= 0.0
            ):
                continue
            name = _safe(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "", f"geom{g}")
            if name in used:
                name = f"{name}_{g}"
            used.add(name)
            specs.append(
                GeomSpec(
                    name=name,
                    geom_id=g,
                    body=self.body_names[body],
                    body_id=body,
                    kind=kind,
                    size=tuple(float(s) for s in m.geom_size[g]),
                    rgba=tuple(float(c) for c in rgba),
                    local=pose_matrix(m.geom_pos[g], m.geom_quat[g]),
                )
            )
        return specs

    @property
    def geom_bodies(self) -> list[int]:
        """Bodies carrying at least one visible geom (the ones the playback animates)."""
        return sorted({g.body_id for g in self.geoms})

    def reference_qpos(self) -> np.ndarray:
        """The model's first keyframe if it has one, else ``qpos0``."""
        if self.model.nkey > 0:
            return self.model.key_qpos[0].copy()
        return self.model.qpos0.copy()

    def body_poses(self, qpos: np.ndarray) -> np.ndarray:
        """World poses (Q, nbody, 7) as [x, y, z, qw, qx, qy, qz] by ``mj_kinematics``."""
        qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
        if qpos.shape[1] != self.model.nq:
            raise ValueError(
                f"qpos has {qpos.shape[1]} columns but the model has nq={self.model.nq}"
            )
        out = np.empty((qpos.shape[0], self.model.nbody, 7))
        d = self._data
        for i, q in enumerate(qpos):
            d.qpos[:] = q
            mujoco.mj_kinematics(self.model, d)
            out[i, :, :3] = d.xpos
            out[i, :, 3:] = d.xquat
        return out

    def root_body(self) -> int:
        """The body carrying the free joint (the floating base), else the first robot body."""
        m = self.model
        for j in range(m.njnt):
            if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
                return int(m.jnt_bodyid[j])
        return self.bodies[0] if self.bodies else 0

    def rigid_body_transforms(self) -> dict[int, np.ndarray]:
        """Body poses of the reference pose relative to the root's ground frame (x, y, yaw).

        Used where there are no MuJoCo states (the LIP backend): the model stands in its
        reference pose and is moved as one rigid body along the recorded CoM and heading.
        """
        ref = self.body_poses(self.reference_qpos()[None])[0]
        root = ref[self.root_body()]
        w, x, y, z = root[3:]
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        c, s = np.cos(yaw), np.sin(yaw)
        ground = np.eye(4)
        ground[:2, :2] = [[c, -s], [s, c]]
        ground[:2, 3] = root[:2]
        inv = np.linalg.inv(ground)
        return {b: inv @ pose_matrix(ref[b, :3], ref[b, 3:]) for b in self.geom_bodies}

    def geom_object(self, spec: GeomSpec) -> tuple[mg.Object, np.ndarray]:
        """The Meshcat object of one geom and its pose in the body frame (shape intrinsics in)."""
        material = mg.MeshLambertMaterial(color=rgba_to_hex(spec.rgba), opacity=spec.rgba[3])
        s = spec.size
        local = spec.local
        if spec.kind == "box":
            geometry = mg.Box([2 * s[0], 2 * s[1], 2 * s[2]])
        elif spec.kind == "sphere":
            geometry = mg.Sphere(s[0])
        elif spec.kind == "ellipsoid":
            geometry = mg.Ellipsoid([s[0], s[1], s[2]])
        elif spec.kind == "cylinder":
            geometry = mg.Cylinder(2 * s[1], s[0])
            local = local @ Y_TO_Z
        elif spec.kind == "capsule":
            geometry = mg.TriangularMeshGeometry(*capsule_mesh(s[0], s[1]))
        else:  # mesh: the compiled vertices and faces (already in the geom frame)
            mesh_id = int(self.model.geom_dataid[spec.geom_id])
            v0, nv = self.model.mesh_vertadr[mesh_id], self.model.mesh_vertnum[mesh_id]
            f0, nf = self.model.mesh_faceadr[mesh_id], self.model.mesh_facenum[mesh_id]
            geometry = mg.TriangularMeshGeometry(
                self.model.mesh_vert[v0 : v0 + nv], self.model.mesh_face[f0 : f0 + nf]
            )
        return mg.Mesh(geometry, material), local
