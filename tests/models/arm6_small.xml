<!-- A small 6-DoF arm for simrun's tests, in the pattern of the desktop arms with a reach of
     about 60 cm: waist, shoulder, elbow, forearm roll, wrist angle and wrist rotate. Its link
     offsets, joint ranges and home pose are those of the public model of the Trossen WidowX
     250 s (MuJoCo Menagerie); its geometry is capsules, its masses and servos are simrun's
     own, and it has no fingers. From home the local step heads for the pose circle's start
     the wrong way round and stays with its shoulder at its range end. -->
<mujoco model="arm6_small">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <joint axis="0 1 0" armature="0.1" damping="0.2" limited="true"/>
    <geom type="capsule" size="0.02" density="600" contype="2" conaffinity="1"/>
    <general gaintype="fixed" biastype="affine" gainprm="50" biasprm="0 -50 -5" ctrllimited="true"/>
  </default>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="1 1 0.05" contype="1" conaffinity="2"/>
    <body name="base_link">
      <geom name="base" type="cylinder" pos="0 0 0.035" size="0.05 0.035"/>
      <body name="shoulder_link" pos="0 0 0.072">
        <joint name="waist" axis="0 0 1" range="-3.14158 3.14158"/>
        <geom fromto="0 0 0 0 0 0.03"/>
        <body name="upper_arm_link" pos="0 0 0.03865">
          <joint name="shoulder" range="-1.88496 1.98968"/>
          <geom fromto="0 0 0 0.04975 0 0.25"/>
          <body name="upper_forearm_link" pos="0.04975 0 0.25">
            <joint name="elbow" range="-2.14675 1.6057"/>
            <geom fromto="0 0 0 0.175 0 0" size="0.018"/>
            <body name="lower_forearm_link" pos="0.175 0 0">
              <joint name="forearm_roll" axis="1 0 0" range="-3.14158 3.14158"/>
              <geom fromto="0 0 0 0.075 0 0" size="0.016"/>
              <body name="wrist_link" pos="0.075 0 0">
                <joint name="wrist_angle" range="-1.74533 2.14675"/>
                <geom fromto="0 0 0 0.065 0 0" size="0.015"/>
                <body name="gripper_link" pos="0.065 0 0">
                  <joint name="wrist_rotate" axis="1 0 0" range="-3.14158 3.14158"/>
                  <geom fromto="0 0 0 0.06 0 0" size="0.015"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="waist" joint="waist" ctrlrange="-3.14158 3.14158"/>
    <general name="shoulder" joint="shoulder" ctrlrange="-1.88496 1.98968"/>
    <general name="elbow" joint="elbow" ctrlrange="-2.14675 1.6057"/>
    <general name="forearm_roll" joint="forearm_roll" ctrlrange="-3.14158 3.14158"/>
    <general name="wrist_angle" joint="wrist_angle" ctrlrange="-1.74533 2.14675"/>
    <general name="wrist_rotate" joint="wrist_rotate" ctrlrange="-3.14158 3.14158"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 -0.96 1.16 0 -0.3 0" ctrl="0 -0.96 1.16 0 -0.3 0"/>
  </keyframe>
</mujoco>
