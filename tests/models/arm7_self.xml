<!-- tests/models/arm7.xml made to touch itself: its links collide with each other (contype
     and conaffinity 1), it has a head on its shoulder and a pedestal at its foot, a cylinder
     and a box on the wrist, and each of MuJoCo's pair rules at work: link2 and link5 are
     <exclude>d, the wrist's marker collides by bits with nothing but is named in a <pair>
     with the head, and neighbouring links are left out by MuJoCo's parent filter. Written for
     the collision tests; not a model of any product. -->
<mujoco model="arm7_self">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <joint armature="0.1" damping="0.5" limited="true"/>
    <geom type="capsule" size="0.04" density="800" contype="1" conaffinity="1"/>
    <general gaintype="fixed" biastype="affine" gainprm="2000" biasprm="0 -2000 -400"/>
    <default class="wrist">
      <general gainprm="500" biasprm="0 -500 -100"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.8 0.8 0.8 1"/>
    <geom name="pedestal" type="box" pos="0 0 0.05" size="0.12 0.12 0.05" rgba="0.3 0.3 0.3 1"/>
    <body name="link1" pos="0 0 0.15">
      <joint name="j1" axis="0 0 1" range="-2.9 2.9"/>
      <geom name="l1" fromto="0 0 0.0 0 0 0.2"/>
      <body name="head" pos="0 0.12 0.2">
        <geom name="head" type="sphere" size="0.06"/>
      </body>
      <body name="link2" pos="0 0 0.2">
        <joint name="j2" axis="0 1 0" range="-2.6 2.6"/>
        <geom name="l2" fromto="0 0 0 0 0 0.2"/>
        <body name="link3" pos="0 0 0.2">
          <joint name="j3" axis="0 0 1" range="-2.9 2.9"/>
          <geom name="l3" fromto="0 0 0 0 0 0.2"/>
          <body name="link4" pos="0 0 0.2">
            <joint name="j4" axis="0 1 0" range="-2.6 2.6"/>
            <geom name="l4" fromto="0 0 0 0 0 0.2" size="0.035"/>
            <body name="link5" pos="0 0 0.2">
              <joint name="j5" axis="0 0 1" range="-2.9 2.9"/>
              <geom name="l5" fromto="0 0 0 0 0 0.2" size="0.035"/>
              <body name="link6" pos="0 0 0.2">
                <joint name="j6" axis="0 1 0" range="-2.6 2.6"/>
                <geom name="l6" type="cylinder" fromto="0 0 0 0 0 0.06" size="0.03"/>
                <body name="link7" pos="0 0 0.06">
                  <joint name="j7" axis="0 0 1" range="-3.0 3.0"/>
                  <geom name="l7" type="box" pos="0 0 0.04" size="0.03 0.05 0.04"/>
                  <geom name="marker" type="sphere" pos="0 0 0.1" size="0.02" contype="0" conaffinity="0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="link2" body2="link5"/>
    <pair geom1="marker" geom2="head"/>
  </contact>
  <actuator>
    <general name="a1" joint="j1" ctrlrange="-2.9 2.9" ctrllimited="true"/>
    <general name="a2" joint="j2" ctrlrange="-2.6 2.6" ctrllimited="true"/>
    <general name="a3" joint="j3" ctrlrange="-2.9 2.9" ctrllimited="true"/>
    <general name="a4" joint="j4" ctrlrange="-2.6 2.6" ctrllimited="true"/>
    <general name="a5" class="wrist" joint="j5" ctrlrange="-2.9 2.9" ctrllimited="true"/>
    <general name="a6" class="wrist" joint="j6" ctrlrange="-2.6 2.6" ctrllimited="true"/>
    <general name="a7" class="wrist" joint="j7" ctrlrange="-3.0 3.0" ctrllimited="true"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.6 0 -1.4 0 0.9 0" ctrl="0 0.6 0 -1.4 0 0.9 0"/>
  </keyframe>
</mujoco>
