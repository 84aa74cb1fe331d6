<!--
  Two UR5e arms side by side, 0.7 m apart, facing the same way: simrun's built-in UR5e
  (models/ur5e.xml: the same bodies, inertials, ranges and servos) twice, with every name
  prefixed "left/" or "right/". Each arm collides with the floor and with the other arm but
  not with itself (contype/conaffinity: left 2/5, right 4/3, floor 1/2), so their links can
  touch between them, where both reach.

  Written for MuJoCo 2.2.2, like the built-in model.
-->
<mujoco model="two_ur5e">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicit" gravity="0 0 -9.81"/>

  <statistic center="0.3 0 0.33" extent="0.9"/>

  <visual>
    <global offwidth="1280" offheight="720" azimuth="135" elevation="-20"/>
    <quality shadowsize="1024" offsamples="2"/>
    <headlight diffuse="0.4 0.4 0.4" ambient="0.2 0.2 0.2" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
  </visual>

  <default>
    <default class="ur5e_material">
      <material specular="0.5" shininess="0.25"/>
    </default>
    <default class="left">
      <joint axis="0 1 0" range="-6.28319 6.28319" armature="0.1" damping="0" frictionloss="0"/>
      <!-- Position servo: force = kp*(ctrl - q) - kv*qdot -->
      <general gaintype="fixed" biastype="affine" ctrlrange="-6.28319 6.28319"
               gainprm="2000" biasprm="0 -2000 -400" forcerange="-150 150"/>
      <!-- This arm touches the floor and the other arm, never itself. -->
      <geom contype="2" conaffinity="5" group="0"/>
      <default class="left_big_joint">
        <default class="left_elbow">
          <joint range="-3.14159 3.14159"/>
          <general ctrlrange="-3.14159 3.14159"/>
        </default>
      </default>
      <default class="left_wrist">
        <general gainprm="500" biasprm="0 -500 -100" forcerange="-28 28"/>
      </default>
    </default>
    <default class="right">
      <joint axis="0 1 0" range="-6.28319 6.28319" armature="0.1" damping="0" frictionloss="0"/>
      <!-- Position servo: force = kp*(ctrl - q) - kv*qdot -->
      <general gaintype="fixed" biastype="affine" ctrlrange="-6.28319 6.28319"
               gainprm="2000" biasprm="0 -2000 -400" forcerange="-150 150"/>
      <!-- This arm touches the floor and the other arm, never itself. -->
      <geom contype="4" conaffinity="3" group="0"/>
      <default class="right_big_joint">
        <default class="right_elbow">
          <joint range="-3.14159 3.14159"/>
          <general ctrlrange="-3.14159 3.14159"/>
        </default>
      </default>
      <default class="right_wrist">
        <general gainprm="500" biasprm="0 -500 -100" forcerange="-28 28"/>
      </default>
    </default>
  </default>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4" rgb2="0.1 0.2 0.3"
             markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="5 5" reflectance="0"/>
    <material class="ur5e_material" name="black" rgba="0.033 0.033 0.033 1"/>
    <material class="ur5e_material" name="jointgray" rgba="0.278 0.278 0.278 1"/>
    <material class="ur5e_material" name="linkgray" rgba="0.82 0.82 0.82 1"/>
    <material class="ur5e_material" name="urblue" rgba="0.49 0.678 0.8 1"/>
    <material name="goal" rgba="1 0.35 0.1 0.35" specular="0"/>
  </asset>

  <worldbody>
    <light name="key" pos="1.2 -1.2 2.6" dir="-0.35 0.4 -0.85" cutoff="35" exponent="2"
           castshadow="true" diffuse="0.7 0.7 0.7" specular="0.2 0.2 0.2"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor" contype="1" conaffinity="2"/>

    <body name="left/base" pos="0 0.35 0" quat="1 0 0 1" childclass="left">
      <inertial mass="4.0" pos="0 0 0" diaginertia="0.00443333 0.00443333 0.0072"/>
      <geom type="cylinder" size="0.075 0.02" pos="0 0 0.02" material="black"/>
      <geom type="cylinder" size="0.06 0.045" pos="0 0 0.085" material="jointgray"/>

      <body name="left/shoulder_link" pos="0 0 0.163">
        <inertial mass="3.7" pos="0 0 0" diaginertia="0.0102675 0.0102675 0.00666"/>
        <joint name="left/shoulder_pan_joint" class="left_big_joint" axis="0 0 1"/>
        <geom type="cylinder" size="0.06 0.06" pos="0 0 -0.01" material="jointgray"/>
        <geom type="cylinder" size="0.061 0.004" pos="0 0 0.052" material="urblue"/>

        <body name="left/upper_arm_link" pos="0 0.138 0" quat="1 0 1 0">
          <inertial mass="8.393" pos="0 0 0.2125" diaginertia="0.133886 0.133886 0.0151074"/>
          <joint name="left/shoulder_lift_joint" class="left_big_joint"/>
          <geom type="cylinder" size="0.061 0.004" pos="0 0.004 0" quat="1 -1 0 0" material="urblue"/>
          <geom type="capsule" fromto="0 -0.065 0.06 0 -0.065 0.365" size="0.05" material="linkgray"/>
          <geom type="cylinder" size="0.06 0.06" pos="0 -0.065 0" quat="1 -1 0 0" material="black"/>
          <geom type="cylinder" size="0.056 0.06" pos="0 -0.075 0.425" quat="1 -1 0 0" material="black"/>
          <geom type="cylinder" size="0.057 0.004" pos="0 -0.013 0.425" quat="1 -1 0 0" material="urblue"/>

          <body name="left/forearm_link" pos="0 -0.131 0.425">
            <inertial mass="2.275" pos="0 0 0.196" diaginertia="0.0311796 0.0311796 0.004095"/>
            <joint name="left/elbow_joint" class="left_elbow"/>
            <geom type="capsule" fromto="0 0 0.06 0 0 0.34" size="0.038" material="linkgray"/>
            <geom type="cylinder" size="0.042 0.05" pos="0 0.05 0.392" quat="1 -1 0 0" material="black"/>

            <body name="left/wrist_1_link" pos="0 0 0.392" quat="1 0 1 0">
              <inertial mass="1.219" pos="0 0.127 0" diaginertia="0.0025599 0.0025599 0.0021942"/>
              <joint name="left/wrist_1_joint" class="left_wrist"/>
              <geom type="cylinder" size="0.043 0.004" pos="0 -0.004 0" quat="1 -1 0 0" material="urblue"/>
              <geom type="cylinder" size="0.04 0.045" pos="0 0.127 0.0" material="jointgray"/>

              <body name="left/wrist_2_link" pos="0 0.127 0">
                <inertial mass="1.219" pos="0 0 0.1" diaginertia="0.0025599 0.0025599 0.0021942"/>
                <joint name="left/wrist_2_joint" class="left_wrist" axis="0 0 1"/>
                <geom type="cylinder" size="0.043 0.004" pos="0 0 0.049" material="urblue"/>
                <geom type="cylinder" size="0.04 0.045" pos="0 0 0.1" quat="1 -1 0 0" material="black"/>

                <body name="left/wrist_3_link" pos="0 0 0.1">
                  <inertial mass="0.1889" pos="0 0.0771683 0" quat="1 0 0 1"
                            diaginertia="0.000132134 9.90863e-05 9.90863e-05"/>
                  <joint name="left/wrist_3_joint" class="left_wrist"/>
                  <geom type="cylinder" size="0.043 0.004" pos="0 0.049 0" quat="1 -1 0 0" material="urblue"/>
                  <geom type="cylinder" size="0.032 0.023" pos="0 0.077 0" quat="1 -1 0 0" material="linkgray"/>
                  <site name="left/attachment_site" pos="0 0.1 0" quat="-1 1 0 0" size="0.005" rgba="0.5 0.5 0.5 0.3" group="4"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="right/base" pos="0 -0.35 0" quat="1 0 0 1" childclass="right">
      <inertial mass="4.0" pos="0 0 0" diaginertia="0.00443333 0.00443333 0.0072"/>
      <geom type="cylinder" size="0.075 0.02" pos="0 0 0.02" material="black"/>
      <geom type="cylinder" size="0.06 0.045" pos="0 0 0.085" material="jointgray"/>

      <body name="right/shoulder_link" pos="0 0 0.163">
        <inertial mass="3.7" pos="0 0 0" diaginertia="0.0102675 0.0102675 0.00666"/>
        <joint name="right/shoulder_pan_joint" class="right_big_joint" axis="0 0 1"/>
        <geom type="cylinder" size="0.06 0.06" pos="0 0 -0.01" material="jointgray"/>
        <geom type="cylinder" size="0.061 0.004" pos="0 0 0.052" material="urblue"/>

        <body name="right/upper_arm_link" pos="0 0.138 0" quat="1 0 1 0">
          <inertial mass="8.393" pos="0 0 0.2125" diaginertia="0.133886 0.133886 0.0151074"/>
          <joint name="right/shoulder_lift_joint" class="right_big_joint"/>
          <geom type="cylinder" size="0.061 0.004" pos="0 0.004 0" quat="1 -1 0 0" material="urblue"/>
          <geom type="capsule" fromto="0 -0.065 0.06 0 -0.065 0.365" size="0.05" material="linkgray"/>
          <geom type="cylinder" size="0.06 0.06" pos="0 -0.065 0" quat="1 -1 0 0" material="black"/>
          <geom type="cylinder" size="0.056 0.06" pos="0 -0.075 0.425" quat="1 -1 0 0" material="black"/>
          <geom type="cylinder" size="0.057 0.004" pos="0 -0.013 0.425" quat="1 -1 0 0" material="urblue"/>

          <body name="right/forearm_link" pos="0 -0.131 0.425">
            <inertial mass="2.275" pos="0 0 0.196" diaginertia="0.0311796 0.0311796 0.004095"/>
            <joint name="right/elbow_joint" class="right_elbow"/>
            <geom type="capsule" fromto="0 0 0.06 0 0 0.34" size="0.038" material="linkgray"/>
            <geom type="cylinder" size="0.042 0.05" pos="0 0.05 0.392" quat="1 -1 0 0" material="black"/>

            <body name="right/wrist_1_link" pos="0 0 0.392" quat="1 0 1 0">
              <inertial mass="1.219" pos="0 0.127 0" diaginertia="0.0025599 0.0025599 0.0021942"/>
              <joint name="right/wrist_1_joint" class="right_wrist"/>
              <geom type="cylinder" size="0.043 0.004" pos="0 -0.004 0" quat="1 -1 0 0" material="urblue"/>
              <geom type="cylinder" size="0.04 0.045" pos="0 0.127 0.0" material="jointgray"/>

              <body name="right/wrist_2_link" pos="0 0.127 0">
                <inertial mass="1.219" pos="0 0 0.1" diaginertia="0.0025599 0.0025599 0.0021942"/>
                <joint name="right/wrist_2_joint" class="right_wrist" axis="0 0 1"/>
                <geom type="cylinder" size="0.043 0.004" pos="0 0 0.049" material="urblue"/>
                <geom type="cylinder" size="0.04 0.045" pos="0 0 0.1" quat="1 -1 0 0" material="black"/>

                <body name="right/wrist_3_link" pos="0 0 0.1">
                  <inertial mass="0.1889" pos="0 0.0771683 0" quat="1 0 0 1"
                            diaginertia="0.000132134 9.90863e-05 9.90863e-05"/>
                  <joint name="right/wrist_3_joint" class="right_wrist"/>
                  <geom type="cylinder" size="0.043 0.004" pos="0 0.049 0" quat="1 -1 0 0" material="urblue"/>
                  <geom type="cylinder" size="0.032 0.023" pos="0 0.077 0" quat="1 -1 0 0" material="linkgray"/>
                  <site name="right/attachment_site" pos="0 0.1 0" quat="-1 1 0 0" size="0.005" rgba="0.5 0.5 0.5 0.3" group="4"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- Where the end effector should be; simrun moves it to the current goal every tick. -->
    <body name="goal" mocap="true" pos="0.49 0.48 0.59">
      <geom type="sphere" size="0.045" material="goal" contype="0" conaffinity="0" group="1"/>
    </body>
  </worldbody>

  <actuator>
    <general class="left_big_joint" name="left/shoulder_pan" joint="left/shoulder_pan_joint"/>
    <general class="left_big_joint" name="left/shoulder_lift" joint="left/shoulder_lift_joint"/>
    <general class="left_elbow" name="left/elbow" joint="left/elbow_joint"/>
    <general class="left_wrist" name="left/wrist_1" joint="left/wrist_1_joint"/>
    <general class="left_wrist" name="left/wrist_2" joint="left/wrist_2_joint"/>
    <general class="left_wrist" name="left/wrist_3" joint="left/wrist_3_joint"/>
    <general class="right_big_joint" name="right/shoulder_pan" joint="right/shoulder_pan_joint"/>
    <general class="right_big_joint" name="right/shoulder_lift" joint="right/shoulder_lift_joint"/>
    <general class="right_elbow" name="right/elbow" joint="right/elbow_joint"/>
    <general class="right_wrist" name="right/wrist_1" joint="right/wrist_1_joint"/>
    <general class="right_wrist" name="right/wrist_2" joint="right/wrist_2_joint"/>
    <general class="right_wrist" name="right/wrist_3" joint="right/wrist_3_joint"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0 -1.5708 -1.5708 1.5708 -1.5708 -1.5708 0"
         ctrl="-1.5708 -1.5708 1.5708 -1.5708 -1.5708 0 -1.5708 -1.5708 1.5708 -1.5708 -1.5708 0"/>
  </keyframe>
</mujoco>
