<!-- A light 6-DoF arm with dry friction on every joint (frictionloss 1 N·m, damping 1
     N·m·s/rad, no armature) and stiff position servos (kp 1000, kv 100): the wrist's inertia is
     so small that, under the implicit integrator, the friction constraint's force is set far
     more by the servos' acceleration than by the joint's speed (DryFriction::force). A
     friction feed-forward from speed alone left 0.43 mm RMS on its circle (0.013 mm now, as without friction). -->
<mujoco model="arm6_light_friction">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <joint damping="1" frictionloss="1" limited="true"/>
    <geom type="capsule" size="0.025" density="600" contype="2" conaffinity="1"/>
    <general gaintype="fixed" biastype="affine" gainprm="1000" biasprm="0 -1000 -100"
      forcerange="-30 30" forcelimited="true" ctrllimited="true"/>
    <default class="wrist">
      <geom size="0.02" density="1500"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="2 2 0.1" contype="1" conaffinity="2" rgba="0.8 0.8 0.8 1"/>
    <body name="base" pos="0 0 0.05">
      <geom type="cylinder" size="0.04 0.05" contype="0" conaffinity="0"/>
      <body name="shoulder" pos="0 0 0.06">
        <joint name="j1" axis="0 0 1" range="-2.6 2.6"/>
        <geom fromto="0 0 0 0 0 0.04"/>
        <body name="upper_arm" pos="0 0 0.05">
          <joint name="j2" axis="0 1 0" range="-1.5 1.5"/>
          <geom fromto="0 0 0 0 0 0.35"/>
          <body name="forearm" pos="0 0 0.35">
            <joint name="j3" axis="0 1 0" range="-2.8 0.2"/>
            <geom fromto="0 0 0 0.25 0 0"/>
            <body name="wrist1" pos="0.25 0 0">
              <joint name="j4" axis="0 1 0" range="-1.5 1.5"/>
              <geom class="wrist" fromto="0 0 0 0.07 0 0"/>
              <body name="wrist2" pos="0.07 0 0">
                <joint name="j5" axis="0 0 1" range="-1.3 1.3"/>
                <geom class="wrist" fromto="0 0 0 0.05 0 0"/>
                <body name="flange" pos="0.05 0 0">
                  <joint name="j6" axis="1 0 0" range="-2.8 2.8"/>
                  <geom class="wrist" fromto="0 0 0 0.04 0 0"/>
                  <site name="tool" pos="0.04 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="base" body2="shoulder"/>
  </contact>
  <actuator>
    <general name="a1" joint="j1" ctrlrange="-2.6 2.6"/>
    <general name="a2" joint="j2" ctrlrange="-1.5 1.5"/>
    <general name="a3" joint="j3" ctrlrange="-2.8 0.2"/>
    <general name="a4" joint="j4" ctrlrange="-1.5 1.5"/>
    <general name="a5" joint="j5" ctrlrange="-1.3 1.3"/>
    <general name="a6" joint="j6" ctrlrange="-2.8 2.8"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0.3 -1.2 0.3 0 0" ctrl="0 0.3 -1.2 0.3 0 0"/>
  </keyframe>
</mujoco>
