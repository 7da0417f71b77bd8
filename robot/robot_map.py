"""Names -> MuJoCo indices for a Digit-like biped (the project's model or a user's MJCF).

The controller addresses the robot only through a :class:`JointNames` mapping: the root
(floating) body, the two sole sites and, per leg, six joints (hip roll, hip yaw, hip pitch,
knee, ankle pitch, ankle roll), each driven by one torque actuator. To run an external Digit
MJCF, pass a JointNames with that file's names (see docs/digit.md), e.g.

    >>> from robot.robot_map import JointNames
    >>> names = JointNames(joints={"left_knee": "knee_joint_left"})
    >>> names.joint("left_knee"), names.joint("right_knee")
    ('knee_joint_left', 'right_knee')

Joints not in ``joints`` keep the project's names. The model must have a free root joint,
one actuator per mapped joint (motor, gear 1 or any gear: limits are read from ctrlrange x
gear) and no other actuated degrees of freedom are needed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

SIDES = ("left", "right")
LEG_JOINTS = ("hip_roll", "hip_yaw", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM_JOINTS = ("shoulder_pitch",)  # optional: used when the model has them


@dataclass(frozen=True)
class JointNames:
    """Project role -> name in the MJCF (identity by default)."""

    joints: dict[str, str] = field(default_factory=dict)
    pelvis_body: str = "pelvis"
    sole_sites: tuple[str, str] = ("left_sole", "right_sole")
    floor_geom: str = "floor"
    foot_bodies: tuple[str, str] = ("left_foot", "right_foot")

    def joint(self, role: str) -> str:
        return self.joints.get(role, role)


class RobotMap:
    """Indices of the robot's bodies, sites, joints and actuators in one compiled model."""

    def __init__(self, model: mujoco.MjModel, names: JointNames | None = None) -> None:
        names = names or JointNames()
        self.names = names
        self.pelvis = _id(model, mujoco.mjtObj.mjOBJ_BODY, names.pelvis_body)
        self.soles = [_id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in names.sole_sites]
        self.feet = [_id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in names.foot_bodies]
        self.floor = _id(model, mujoco.mjtObj.mjOBJ_GEOM, names.floor_geom)
        root_jnt = model.body_jntadr[self.pelvis]
        if root_jnt < 0 or model.jnt_type[root_jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body '{names.pelvis_body}' has no free joint")
        self.root_qpos = int(model.jnt_qposadr[root_jnt])
        self.root_dof = int(model.jnt_dofadr[root_jnt])
        self.joint_ids: dict[str, int] = {}
        self.qpos_adr: dict[str, int] = {}
        self.dof_adr: dict[str, int] = {}
        for side in SIDES:
            for j in LEG_JOINTS:
                role = f"{side}_{j}"
                jid = _id(model, mujoco.mjtObj.mjOBJ_JOINT, names.joint(role))
                self.joint_ids[role] = jid
                self.qpos_adr[role] = int(model.jnt_qposadr[jid])
                self.dof_adr[role] = int(model.jnt_dofadr[jid])
        # Arm joints are optional (an external model may have rigid arms).
        self.arm_roles: list[str] = []
        for side in SIDES:
            for j in ARM_JOINTS:
                role = f"{side}_{j}"
                jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, names.joint(role))
                if jid >= 0:
                    self.arm_roles.append(role)
                    self.joint_ids[role] = int(jid)
                    self.qpos_adr[role] = int(model.jnt_qposadr[jid])
                    self.dof_adr[role] = int(model.jnt_dofadr[jid])
        # One actuator per joint; controller torques are in actuator order.
        act_of_joint = {}
        for a in range(model.nu):
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                act_of_joint[int(model.actuator_trnid[a, 0])] = a
        self.actuators = np.zeros(model.nu, dtype=int) - 1
        self.actuated_dofs = np.zeros(model.nu, dtype=int)
        self.torque_limit = np.zeros(model.nu)
        self.gear = np.ones(model.nu)
        # Back-EMF of an affine-bias actuator (force = ctrl - kv * actuator velocity), in joint
        # units (Nm s/rad), and the joint speed at which it leaves no torque along the motion.
        self.back_emf = np.zeros(model.nu)
        self.speed_limit = np.full(model.nu, np.inf)
        roles = [f"{s}_{j}" for s in SIDES for j in LEG_JOINTS] + self.arm_roles
        if len(act_of_joint) < len(roles):
            raise ValueError("the model needs one joint actuator per leg joint")
        for role in roles:
            jid = self.joint_ids[role]
            if jid not in act_of_joint:
                raise ValueError(f"joint '{names.joint(role)}' has no actuator")
            a = act_of_joint[jid]
            self.actuated_dofs[a] = self.dof_adr[role]
            gear = float(model.actuator_gear[a, 0])
            self.gear[a] = gear
            lim = np.abs(model.actuator_ctrlrange[a]).max() * abs(gear)
            self.torque_limit[a] = lim if model.actuator_ctrllimited[a] else 1e6
            if model.actuator_forcelimited[a]:
                force = np.abs(model.actuator_forcerange[a]).max() * abs(gear)
                self.torque_limit[a] = min(self.torque_limit[a], force)
            if model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE:
                kv = -float(model.actuator_biasprm[a, 2]) * gear * gear
                self.back_emf[a] = kv
                if kv > 0 and model.actuator_ctrllimited[a]:
                    self.speed_limit[a] = lim / kv
            if not np.isfinite(self.speed_limit[a]):  # no motor model: the published figure
                self.speed_limit[a] = PEAK_JOINT_SPEED.get(role.split("_", 1)[1], np.inf)
        self.actuated_roles = [""] * model.nu
        for role in roles:
            self.actuated_roles[act_of_joint[self.joint_ids[role]]] = role
        if "" in self.actuated_roles:
            raise ValueError("every actuator must drive a leg or arm joint of the mapping")
        self.arm_dofs = np.array([self.dof_adr[r] for r in self.arm_roles], dtype=int)
        self.leg_dofs = {
            side: np.array([self.dof_adr[f"{side}_{j}"] for j in LEG_JOINTS]) for side in SIDES
        }
        self.leg_qpos = {
            side: np.array([self.qpos_adr[f"{side}_{j}"] for j in LEG_JOINTS]) for side in SIDES
        }
        self.ankle_dofs = {
            side: np.array([self.dof_adr[f"{side}_{j}"] for j in ("ankle_pitch", "ankle_roll")])
            for side in SIDES
        }
        self.ankle_joint = [self.joint_ids[f"{side}_ankle_roll"] for side in SIDES]
        # Every geom in the robot's subtree, and which of them belong to the feet.
        body_root = model.body_rootid
        self.robot_geoms = np.array(
            [g for g in range(model.ngeom) if body_root[model.geom_bodyid[g]] == self.pelvis]
        )
        foot_set = set(self.feet)
        self.foot_geoms = np.array(
            [g for g in self.robot_geoms if int(model.geom_bodyid[g]) in foot_set]
        )
        self.mass = float(model.body_subtreemass[self.pelvis])

    def ctrl_for_torque(self, tau: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Actuator controls that give joint torques ``tau`` at joint speeds ``qvel`` (the
        back-EMF fed forward; MuJoCo clamps ctrl and force to the motor's ranges)."""
        return (tau + self.back_emf * qvel[self.actuated_dofs]) / self.gear


# Published Digit v3 peak joint speeds, rad/s (shared/digit/FACTS.md; toe for both ankle joints).
# The shoulder has no published figure: assumed the toe actuator's.
PEAK_JOINT_SPEED = {
    "hip_roll": 4.58, "hip_yaw": 7.33, "hip_pitch": 8.51, "knee": 8.51, "ankle_pitch": 11.52,
    "ankle_roll": 11.52, "shoulder_pitch": 11.52,
}  # fmt: skip


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"model has no {kind.name[6:].lower()} named '{name}'")
    return int(i)
