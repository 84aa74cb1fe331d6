<!-- The built-in UR5e (models/ur5e.xml) with a 4 cm box at (0.5, -0.1, 0.5) m, colliding
     with the arm as the floor does: on the path of trajectories/circle.toml, which passes
     through its centre. -->
<mujoco model="ur5e_box">
  <include file="../../models/ur5e.xml"/>
  <worldbody>
    <geom name="box" type="box" size="0.02 0.02 0.02" pos="0.5 -0.1 0.5" contype="1" conaffinity="2" rgba="0.8 0.3 0.3 1"/>
  </worldbody>
</mujoco>
