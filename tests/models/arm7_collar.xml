<!-- tests/models/arm7.xml with a hub on its first link and a collar fixed to the world
     beside it, 2.0-2.6 mm apart whichever way the first joint turns: the hub sits 0.3 mm off
     the joint's axis, so the gap changes a little as it turns, as two links' hulls around a
     joint do in many public models. Inside simrun's default 5 mm margin from the start, and
     never touching. Written for the collision tests; not a model of any product. -->
<mujoco model="arm7_collar">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <joint armature="0.1" damping="0.5" limited="true"/>
    <geom type="capsule" size="0.04" density="800" contype="2" conaffinity="1"/>
    <general gaintype="fixed" biastype="affine" gainprm="2000" biasprm="0 -2000 -400"/>
    <default class="wrist">
      <general gainprm="500" biasprm="0 -500 -100"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="1" conaffinity="2" rgba="0.8 0.8 0.8 1"/>
    <geom name="collar" type="box" pos="0.0723 0 0.2" size="0.01 0.02 0.02" contype="1" conaffinity="2" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.15">
      <joint name="j1" axis="0 0 1" range="-2.9 2.9"/>
      <geom fromto="0 0 -0.15 0 0 0.2"/>
      <geom name="hub" type="cylinder" pos="0.000162 0.000252 0.05" size="0.06 0.02" rgba="0.5 0.5 0.7 1"/>
      <body name="link2" pos="0 0 0.2">
        <joint name="j2" axis="0 1 0" range="-2.0 2.0"/>
        <geom fromto="0 0 0 0 0 0.2"/>
        <body name="link3" pos="0 0 0.2">
          <joint name="j3" axis="0 0 1" range="-2.9 2.9"/>
          <geom fromto="0 0 0 0 0 0.2"/>
          <body name="link4" pos="0 0 0.2">
            <joint name="j4" axis="0 1 0" range="-2.0 2.0"/>
            <geom fromto="0 0 0 0 0 0.2" size="0.035"/>
            <body name="link5" pos="0 0 0.2">
              <joint name="j5" axis="0 0 1" range="-2.9 2.9"/>
              <geom fromto="0 0 0 0 0 0.2" size="0.035"/>
              <body name="link6" pos="0 0 0.2">
                <joint name="j6" axis="0 1 0" range="-2.0 2.0"/>
                <geom fromto="0 0 0 0 0 0.06" size="0.03"/>
                <body name="link7" pos="0 0 0.06">
                  <joint name="j7" axis="0 0 1" range="-3.0 3.0"/>
                  <geom fromto="0 0 0 0 0 0.06" size="0.03"/>
                  <site name="flange" pos="0 0 0.06"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="a1" joint="j1" ctrlrange="-2.9 2.9" ctrllimited="true"/>
    <general name="a2" joint="j2" ctrlrange="-2.0 2.0" ctrllimited="true"/>
    <general name="a3" joint="j3" ctrlrange="-2.9 2.9" ctrllimited="true"/>
    <general name="a4" joint="j4" ctrlrange="-2.0 2.0" ctrllimited="true"/>
    <general name="a5" class="wrist" joint="j5" ctrlrange="-2.9 2.9" ctrllimited="true"/>
    <general name="a6" class="wrist" joint="j6" ctrlrange="-2.0 2.0" ctrllimited="true"/>
    <general name="a7" class="wrist" joint="j7" ctrlrange="-3.0 3.0" ctrllimited="true"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.6 0 -1.4 0 0.9 0" ctrl="0 0.6 0 -1.4 0 0.9 0"/>
  </keyframe>
</mujoco>
