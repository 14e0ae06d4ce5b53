"""Peer for benches/physics.rs: the same cell stepped by PyBullet.

The bundled URDF (same file, same collision primitives), a table box, a five-box tray and the
22 mm part as a cylinder, dt = 1 ms, the arm held by position control, DIRECT mode (no GUI).
Prints one line: `pybullet steps_per_s=<float> iterations=<n>`.
"""
import sys
import time

import pybullet as p

urdf, steps, iterations = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
p.connect(p.DIRECT)
p.setGravity(0, 0, -9.81)
p.setTimeStep(0.001)
if iterations > 0:
    p.setPhysicsEngineParameter(numSolverIterations=iterations)
robot = p.loadURDF(urdf, useFixedBase=True)
home = [0.0, 0.267, 1.836, 0.0, 1.039, 0.0]
movable = [j for j in range(p.getNumJoints(robot)) if p.getJointInfo(robot, j)[2] != p.JOINT_FIXED]
for j, q in zip(movable, home + [0.02, 0.02]):
    p.resetJointState(robot, j, q)
p.setJointMotorControlArray(robot, movable, p.POSITION_CONTROL, targetPositions=home + [0.02, 0.02])


def box(half, pos):
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    return p.createMultiBody(0, col, basePosition=pos)


box([0.6, 0.5, 0.025], [0.3, 0.0, -0.025])
for half, pos in [
    ([0.088, 0.088, 0.004], [0.45, 0.15, 0.004]),
    ([0.004, 0.088, 0.0125], [0.534, 0.15, 0.0205]),
    ([0.004, 0.088, 0.0125], [0.366, 0.15, 0.0205]),
    ([0.08, 0.004, 0.0125], [0.45, 0.234, 0.0205]),
    ([0.08, 0.004, 0.0125], [0.45, 0.066, 0.0205]),
]:
    box(half, pos)
part = p.createCollisionShape(p.GEOM_CYLINDER, radius=0.011, height=0.034)
p.createMultiBody(0.049, part, basePosition=[0.45, 0.15, 0.025])

for _ in range(200):
    p.stepSimulation()
t0 = time.perf_counter()
for _ in range(steps):
    p.stepSimulation()
dt = time.perf_counter() - t0
print(f"pybullet steps_per_s={steps / dt:.1f} iterations={iterations if iterations > 0 else 50}")
