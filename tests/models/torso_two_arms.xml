<!-- Two 4-DoF arms on one torso that turns about the vertical, written for simrun's tests of
     several end effectors: the waist joint moves both hands, so a solve of both tasks must
     share it. Position servos on every joint, a home keyframe with the elbows bent. Not a
     model of any product. -->
<mujoco model="torso_two_arms">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <joint armature="0.1" damping="0.5" limited="true" range="-2.6 2.6"/>
    <geom type="capsule" size="0.035" density="800" contype="2" conaffinity="1"/>
    <general gaintype="fixed" biastype="affine" gainprm="2000" biasprm="0 -2000 -400"
             ctrllimited="true" ctrlrange="-2.6 2.6"/>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="1" conaffinity="2" rgba="0.8 0.8 0.8 1"/>
    <body name="torso" pos="0 0 0.5">
      <joint name="waist" axis="0 0 1"/>
      <geom name="chest" type="box" size="0.08 0.2 0.2" pos="0 0 0.1" contype="0" conaffinity="0"/>
      <body name="l_upper" pos="0 0.25 0.25">
        <joint name="l_shoulder_pitch" axis="0 1 0"/>
        <joint name="l_shoulder_yaw" axis="0 0 1"/>
        <geom fromto="0 0 0 0.25 0 0"/>
        <body name="l_fore" pos="0.25 0 0">
          <joint name="l_elbow" axis="0 1 0"/>
          <geom fromto="0 0 0 0.22 0 0" size="0.03"/>
          <body name="l_hand" pos="0.22 0 0">
            <joint name="l_wrist" axis="1 0 0"/>
            <geom fromto="0 0 0 0.06 0 0" size="0.025"/>
            <site name="l_tip" pos="0.06 0 0"/>
          </body>
        </body>
      </body>
      <body name="r_upper" pos="0 -0.25 0.25">
        <joint name="r_shoulder_pitch" axis="0 1 0"/>
        <joint name="r_shoulder_yaw" axis="0 0 1"/>
        <geom fromto="0 0 0 0.25 0 0"/>
        <body name="r_fore" pos="0.25 0 0">
          <joint name="r_elbow" axis="0 1 0"/>
          <geom fromto="0 0 0 0.22 0 0" size="0.03"/>
          <body name="r_hand" pos="0.22 0 0">
            <joint name="r_wrist" axis="1 0 0"/>
            <geom fromto="0 0 0 0.06 0 0" size="0.025"/>
            <site name="r_tip" pos="0.06 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="waist" joint="waist"/>
    <general name="l_shoulder_pitch" joint="l_shoulder_pitch"/>
    <general name="l_shoulder_yaw" joint="l_shoulder_yaw"/>
    <general name="l_elbow" joint="l_elbow"/>
    <general name="l_wrist" joint="l_wrist"/>
    <general name="r_shoulder_pitch" joint="r_shoulder_pitch"/>
    <general name="r_shoulder_yaw" joint="r_shoulder_yaw"/>
    <general name="r_elbow" joint="r_elbow"/>
    <general name="r_wrist" joint="r_wrist"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0.1  0.4 0.2 0.9 0  0.4 -0.2 0.9 0" ctrl="0.1  0.4 0.2 0.9 0  0.4 -0.2 0.9 0"/>
  </keyframe>
</mujoco>
