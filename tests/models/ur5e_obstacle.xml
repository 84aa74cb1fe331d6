<!-- The built-in UR5e (models/ur5e.xml) with a post standing in the built-in circle's path:
     the circle runs around (0.5, 0, 0.5) m with radius 0.1 m, and the post (6 cm square, from
     the floor to 0.8 m) stands on it at (0.5, -0.1), away from where the arm starts (home).
     The wrist must stop at the post while the goal passes through it, then follow again. -->
<mujoco model="ur5e_obstacle">
  <include file="../../models/ur5e.xml"/>
  <worldbody>
    <geom name="obstacle" type="box" pos="0.5 -0.1 0.4" size="0.03 0.03 0.4" contype="1" conaffinity="2" rgba="0.8 0.3 0.3 1"/>
  </worldbody>
</mujoco>
