"""Block-Picking's pybullet scene (docs/method.md#block-picking), on the host: gymnasium-style reset/step.

Kept free of JAX so that a worker process of envs_py/pool.py loads pybullet alone.

The scene, built in code in DIRECT mode (no GUI, no files): a table (a plane), two
4 cm cubes that look alike, one of them held to the table by a fixed constraint, and a
floating two-finger gripper (a palm on a fixed constraint that the step moves, and two
prismatic fingers under position control). A floating gripper rather than pybullet_data's
Kuka: the action moves the fingertips in Cartesian steps, which a constraint does exactly
while an arm would need inverse kinematics that can fail near the workspace's edges,
and its mass and contacts are what lifting and "feeling" need.

Action in [-1, 1]^4, mapped as the reference: openness g = (a0 + 1) / 2 (absolute, 0
closed, 1 open) and (dx, dy, dz) = 0.05 (a1, a2, a3) metres from the fingertips' centre
(its last target, or where it is if something stopped it), the target clipped to the workspace x [0.3, 0.7], y [-0.2, 0.2], z [0.01, 0.25]
(the palm's constraint pulls toward it with at most 60 N, so a block can stop it). An episode ends
on success (the movable block's centre above LIFT_HEIGHT, reward 1) or after 50 steps.

Observation, one float32 vector: the height map (84 x 84, metres above the table,
clipped to [0, 0.2], from TinyRenderer's depth buffer of a camera 1 m above the
workspace centre looking down), then the holding flag and the last reward, then the
privileged state (STATE_FIELDS). Which block moves is drawn from the reset's seed
(movable="random") or alternates at every reset of an instance, as the reference
(movable="alternate", starting with block 0); block positions and the gripper's start
are drawn from the seed.
"""
import numpy as np

IMAGE = 84
MAX_EPISODE_STEPS = 50
WORKSPACE_LOW = np.array([0.3, -0.2, 0.01])
WORKSPACE_HIGH = np.array([0.7, 0.2, 0.25])
STEP_METRES = 0.05
BLOCK_HALF = 0.02
LIFT_HEIGHT = 0.1  # the movable block's centre above this: picked (it rests at 0.02)
MAX_HEIGHT = 0.2  # the height map's clip
FINGER_OPEN = 0.045  # each finger's distance from the centre line when fully open (m)
# Closed on a block the fingers' centres stand its width plus a finger's thickness apart
# (0.05 m; the block need not be centred between them); fingers nearer together than
# this hold nothing between them.
GRASP_MIN_GAP = 0.03
FINGER_HALF = (0.01, 0.005, 0.03)  # finger box half extents (x, y: its thickness, z)
PALM_HALF = (0.02, 0.06, 0.01)  # (x, y, z)
SUBSTEPS = 24  # 240 Hz physics: 0.1 s per action
TRACKING = 0.01  # metres: the fingertips farther than this from their target were stopped
CAMERA_HEIGHT, CAMERA_FOV = 1.0, 26.0  # metres above the table; degrees: sees about 0.46 m across
STATE_FIELDS = ("gripper x", "gripper y", "gripper z", "openness", "holding",
                "block0 x", "block0 y", "block0 z", "block1 x", "block1 y", "block1 z", "movable")
STATE_SIZE = len(STATE_FIELDS)
OBS_SIZE = IMAGE * IMAGE + 2 + STATE_SIZE


def _pybullet():
    try:
        import pybullet
    except ImportError as error:
        raise ImportError(f"Block-Picking needs pybullet ({error}); install it with: pip install -e \".[bullet]\"") from None
    return pybullet


class BlockPickingSim:
    """One pybullet instance of the task (its own DIRECT client)."""

    def __init__(self, movable: str = "random"):
        self.check_movable(movable)
        self.p = _pybullet()
        self.movable_rule = movable
        self.client = self.p.connect(self.p.DIRECT)
        self.resets = 0
        centre = (WORKSPACE_LOW + WORKSPACE_HIGH) / 2
        self._view = self.p.computeViewMatrix([centre[0], centre[1], CAMERA_HEIGHT], [centre[0], centre[1], 0.0],
                                              [1, 0, 0], physicsClientId=self.client)
        self._near, self._far = 0.5, CAMERA_HEIGHT + 0.1
        self._projection = self.p.computeProjectionMatrixFOV(CAMERA_FOV, 1.0, self._near, self._far,
                                                             physicsClientId=self.client)

    @staticmethod
    def check_movable(movable: str) -> None:
        if movable not in ("random", "alternate"):
            raise ValueError(f"block_picking: movable must be 'random' or 'alternate', got {movable!r}")
        _pybullet()

    # -- the scene ---------------------------------------------------------------------

    def _build(self, rng: np.random.Generator):
        p, c = self.p, self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1 / 240, physicsClientId=c)
        table = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        p.createMultiBody(0, table, physicsClientId=c)
        # Two blocks at least 0.1 m apart, inside the workspace with a margin.
        while True:
            xy = rng.uniform(WORKSPACE_LOW[:2] + 0.05, WORKSPACE_HIGH[:2] - 0.05, size=(2, 2))
            if np.linalg.norm(xy[0] - xy[1]) >= 0.1:
                break
        cube = p.createCollisionShape(p.GEOM_BOX, halfExtents=[BLOCK_HALF] * 3, physicsClientId=c)
        self.blocks = [p.createMultiBody(0.05, cube, basePosition=[x, y, BLOCK_HALF], physicsClientId=c) for x, y in xy]
        for block in self.blocks:
            p.changeDynamics(block, -1, lateralFriction=1.0, physicsClientId=c)
        fixed = self.blocks[1 - self.movable]
        p.createConstraint(fixed, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [*xy[1 - self.movable], BLOCK_HALF],
                           physicsClientId=c)
        # The gripper: palm (base) and two fingers on prismatic joints along y.
        palm = p.createCollisionShape(p.GEOM_BOX, halfExtents=PALM_HALF, physicsClientId=c)
        finger = p.createCollisionShape(p.GEOM_BOX, halfExtents=FINGER_HALF, physicsClientId=c)
        start = np.array([rng.uniform(0.4, 0.6), rng.uniform(-0.1, 0.1), 0.2])
        self.tip_offset = PALM_HALF[2] + 2 * FINGER_HALF[2]  # palm centre above the fingertips
        finger_z = -(PALM_HALF[2] + FINGER_HALF[2])
        self.gripper = p.createMultiBody(
            0.5, palm, basePosition=start + [0, 0, self.tip_offset],
            linkMasses=[0.05, 0.05], linkCollisionShapeIndices=[finger, finger], linkVisualShapeIndices=[-1, -1],
            linkPositions=[[0, 0, finger_z], [0, 0, finger_z]], linkOrientations=[[0, 0, 0, 1]] * 2,
            linkInertialFramePositions=[[0, 0, 0]] * 2, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
            linkParentIndices=[0, 0], linkJointTypes=[p.JOINT_PRISMATIC] * 2, linkJointAxis=[[0, -1, 0], [0, 1, 0]],
            physicsClientId=c)
        for j in (0, 1):
            p.changeDynamics(self.gripper, j, lateralFriction=1.0, jointLowerLimit=0.0, jointUpperLimit=FINGER_OPEN,
                             physicsClientId=c)
            p.resetJointState(self.gripper, j, FINGER_OPEN, physicsClientId=c)
        self.hold = p.createConstraint(self.gripper, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                       start + [0, 0, self.tip_offset], physicsClientId=c)
        self.target, self.openness = start, 1.0

    def _tip(self) -> np.ndarray:
        pos, _ = self.p.getBasePositionAndOrientation(self.gripper, physicsClientId=self.client)
        return np.asarray(pos) - [0, 0, self.tip_offset]

    def _holding(self) -> bool:
        """A grasp (of either block; only lifting tells whether it moves): both fingers
        touch the same block and stand apart by about its width, held there by it. A
        closed gripper's fingers coincide, so touching a block with them is no grasp."""
        p, c = self.p, self.client
        gap = sum(p.getJointState(self.gripper, j, physicsClientId=c)[0] for j in (0, 1))
        if gap < GRASP_MIN_GAP:
            return False
        return any(all(p.getContactPoints(self.gripper, block, j, -1, physicsClientId=c) for j in (0, 1))
                   for block in self.blocks)

    def _heights(self) -> np.ndarray:
        p = self.p
        _, _, _, depth, _ = p.getCameraImage(IMAGE, IMAGE, self._view, self._projection, renderer=p.ER_TINY_RENDERER,
                                             physicsClientId=self.client)
        buffer = np.asarray(depth, np.float64).reshape(IMAGE, IMAGE)
        metres = self._far * self._near / (self._far - (self._far - self._near) * buffer)
        return np.clip(CAMERA_HEIGHT - metres, 0.0, MAX_HEIGHT).astype(np.float32)

    def side_view(self, size: int = 160) -> np.ndarray:
        """An RGB picture of the scene from the side (for figures and `cosil render`)."""
        p, c = self.p, self.client
        view = p.computeViewMatrix([0.95, -0.45, 0.45], [0.5, 0.0, 0.05], [0, 0, 1], physicsClientId=c)
        projection = p.computeProjectionMatrixFOV(40, 1.0, 0.1, 3.0, physicsClientId=c)
        rgb = p.getCameraImage(size, size, view, projection, renderer=p.ER_TINY_RENDERER, physicsClientId=c)[2]
        return np.asarray(rgb, np.uint8).reshape(size, size, 4)[..., :3]

    def _observe(self, reward: float) -> np.ndarray:
        p, c = self.p, self.client
        holding = float(self._holding())
        blocks = [np.asarray(p.getBasePositionAndOrientation(b, physicsClientId=c)[0]) for b in self.blocks]
        state = np.concatenate([self._tip(), [self.openness, holding], blocks[0], blocks[1], [self.movable]])
        return np.concatenate([self._heights().ravel(), [holding, reward], state]).astype(np.float32)

    # -- gymnasium-style API -----------------------------------------------------------

    def reset(self, seed=None):
        rng = np.random.default_rng(seed)
        if self.movable_rule == "random":
            self.movable = int(rng.integers(2))
        else:
            self.movable = self.resets % 2
        self.resets += 1
        self._build(rng)
        self.steps = 0
        return self._observe(0.0), {}

    def step(self, action):
        p, c = self.p, self.client
        a = np.clip(np.asarray(action, np.float64), -1.0, 1.0)
        self.openness = (a[0] + 1.0) / 2.0
        # Moves are relative to the last target while the fingertips follow it (a few mm
        # of lag, so free moves are exact), and to where the fingertips are when something
        # stopped them, so that a blocked gripper does not wind its target up.
        tip = self._tip()
        start = self.target if np.linalg.norm(self.target - tip) < TRACKING else tip
        self.target = np.clip(start + STEP_METRES * a[1:], WORKSPACE_LOW, WORKSPACE_HIGH)
        for j in (0, 1):
            p.setJointMotorControl2(self.gripper, j, p.POSITION_CONTROL, targetPosition=self.openness * FINGER_OPEN,
                                    force=10.0, maxVelocity=0.3, physicsClientId=c)
        for k in range(SUBSTEPS):
            pivot = start + (self.target - start) * min(1.0, (k + 1) / (SUBSTEPS // 2))
            p.changeConstraint(self.hold, jointChildPivot=list(pivot + [0, 0, self.tip_offset]), maxForce=60.0,
                               physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        self.steps += 1
        lifted = p.getBasePositionAndOrientation(self.blocks[self.movable], physicsClientId=c)[0][2] > LIFT_HEIGHT
        reward = float(lifted)
        return self._observe(reward), reward, bool(lifted), self.steps >= MAX_EPISODE_STEPS and not lifted, {}

    def close(self):
        if self.client is not None:
            self.p.disconnect(physicsClientId=self.client)
            self.client = None
