<!-- The built-in UR5e (models/ur5e.xml) with a ball of 3 cm radius at (0.5, -0.1, 0.5) m,
     beside the path of trajectories/circle.toml: the wrist must pass it at the margin. -->
<mujoco model="ur5e_ball">
  <include file="../../models/ur5e.xml"/>
  <worldbody>
    <geom name="ball" type="sphere" size="0.03" pos="0.5 -0.1 0.5" contype="1" conaffinity="2" rgba="0.8 0.3 0.3 1"/>
  </worldbody>
</mujoco>
