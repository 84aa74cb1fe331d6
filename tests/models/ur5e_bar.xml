<!-- The built-in UR5e (models/ur5e.xml) with a horizontal bar, 2 cm square and 16 cm long,
     across the path of trajectories/circle.toml: along y at x = 0.5 m, 0.5 m up, from the
     circle's centre line to 6 cm outside the circle, so the path meets it where it passes
     (0.5, -0.1, 0.5) m, and the way past is over it or under it. It collides with the arm as
     the floor does. -->
<mujoco model="ur5e_bar">
  <include file="../../models/ur5e.xml"/>
  <worldbody>
    <geom name="bar" type="box" size="0.01 0.08 0.01" pos="0.5 -0.1 0.5" contype="1" conaffinity="2" rgba="0.3 0.4 0.8 1"/>
  </worldbody>
</mujoco>
