<!-- The arena every robot is built on: a floor, a light and a camera that tracks the robot.
     vsr_mj/arena.py sets the timestep, integrator, gravity and contact parameters
     from config, and vsr_mj/robot.py adds the voxels. Lengths in metres. -->
<mujoco model="vsr_arena">
  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <quality shadowsize="4096"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.75 0.88" rgb2="0.95 0.96 0.98" width="256" height="256"/>
    <!-- 2x2 checks per tile, 50 tiles per metre: each check is 1 cm, one voxel side. -->
    <texture name="checker" type="2d" builtin="checker" width="64" height="64"
             rgb1="0.82 0.82 0.80" rgb2="0.62 0.63 0.66" mark="none"/>
    <material name="floor" texture="checker" texrepeat="50 50" texuniform="true" reflectance="0"/>
    <material name="voxel" rgba="0.30 0.55 0.85 1" specular="0.2"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 -1 2" dir="0 0.5 -1" directional="true" castshadow="true"/>
    <!-- 10 m to either side of the start along x; the paper's best robots travel about 3 m. -->
    <geom name="floor" type="plane" size="10 0.5 0.05" material="floor"/>
    <!-- Follows the centre of mass of the world's subtree, i.e. of the robot. -->
    <camera name="track" mode="trackcom" pos="0 -0.13 0.045" xyaxes="1 0 0 0 0.3 1"/>
  </worldbody>
</mujoco>
