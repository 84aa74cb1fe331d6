<!-- The built-in UR5e (models/ur5e.xml) over a table: its top at z = 0.3 m spans the region
     under the built-in circle, so a path that dips below 0.3 m runs into it. -->
<mujoco model="ur5e_table">
  <include file="../../models/ur5e.xml"/>
  <worldbody>
    <geom name="table" type="box" pos="0.55 0 0.28" size="0.2 0.3 0.02" contype="1" conaffinity="2" rgba="0.55 0.4 0.3 1"/>
  </worldbody>
</mujoco>
