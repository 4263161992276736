"""Per-step cost of the model levers of issue 5: pure C microseconds per MuJoCo step per simulation.

    python benchmarks/levers.py

Each variant of the physics/sim config is stepped at rest controls, P = 31 simulations on one
thread, 2,000 steps; the README's lever table quotes these figures.
"""

import time, numpy as np, sys
from mujoco import batch as B
from vsr_mj import morphology
from vsr_mj.robot import Robot
from vsr_mj.config import PhysicsConfig, SimConfig
def us(name, phys={}, sim={}, P=31, n=2000):
    r=Robot(morphology.builtin(name), PhysicsConfig(**phys), SimConfig(**sim)); b=B.Batch(r.model,P,1); b.reset(keyframe=r.rest_key)
    b.step(nstep=200); t=time.perf_counter(); b.step(nstep=n); return (time.perf_counter()-t)/n/P*1e6
variants = [("base",{}, {}), ("sphere",{"collision_shape":"sphere"},{}), ("elliptic",{},{"cone":"elliptic"}),
  ("sphere+elliptic",{"collision_shape":"sphere"},{"cone":"elliptic"}), ("iter10",{},{"solver_iterations":10}),
  ("cg",{},{"solver":"cg"}), ("pgs",{},{"solver":"pgs"}), ("sparse",{},{"jacobian":"sparse"}),
  ("sphere+pgs",{"collision_shape":"sphere"},{"solver":"pgs"}),("sphere+cg",{"collision_shape":"sphere"},{"solver":"cg"})]
if __name__ == "__main__":
  for name in ["worm","tripod"]:
    print(name, "  ".join("%s %.1f"%(v, us(name,p,s)) for v,p,s in variants))
