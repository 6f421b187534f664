<!-- A walker posed by keyframe "home" (too high above its own ground, knees bent), with a
     hinged tail on the midline, degrees, euler angles and default classes. -->
<mujoco model="keyed walker">
  <compiler angle="degree"/>
  <default>
    <default class="limb">
      <joint type="hinge" axis="0 1 0" range="-90 90" damping="0.5"/>
      <geom type="capsule" size="0.03" rgba="0.2 0.4 0.8 1"/>
      <default class="paw">
        <geom type="sphere" size="0.04" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="5 5 0.1" rgba="0.9 0.9 0.9 1"/>
    <light pos="0 0 3" dir="0 0 -1"/>
    <body name="chassis" pos="0 0 0.5">
      <joint name="float" type="free"/>
      <geom type="box" size="0.25 0.12 0.05" rgba="0.9 0.7 0.1 1"/>
      <body name="FL" pos="0.2 0.15 0" childclass="limb">
        <joint name="FL_hip"/>
        <geom fromto="0 0 0 0 0 -0.2"/>
        <body name="FL_lower" pos="0 0 -0.2">
          <joint name="FL_knee" range="-150 0"/>
          <geom fromto="0 0 0 0 0 -0.2"/>
          <geom class="paw" pos="0 0 -0.2"/>
        </body>
      </body>
      <body name="FR" pos="0.2 -0.15 0" childclass="limb">
        <joint name="FR_hip"/>
        <geom fromto="0 0 0 0 0 -0.2"/>
        <body name="FR_lower" pos="0 0 -0.2">
          <joint name="FR_knee" range="-150 0"/>
          <geom fromto="0 0 0 0 0 -0.2"/>
          <geom class="paw" pos="0 0 -0.2"/>
        </body>
      </body>
      <body name="HL" pos="-0.2 0.15 0" childclass="limb">
        <joint name="HL_hip"/>
        <geom fromto="0 0 0 0 0 -0.2"/>
        <body name="HL_lower" pos="0 0 -0.2">
          <joint name="HL_knee" range="-150 0"/>
          <geom fromto="0 0 0 0 0 -0.2"/>
          <geom class="paw" pos="0 0 -0.2"/>
        </body>
      </body>
      <body name="HR" pos="-0.2 -0.15 0" childclass="limb">
        <joint name="HR_hip"/>
        <geom fromto="0 0 0 0 0 -0.2"/>
        <body name="HR_lower" pos="0 0 -0.2">
          <joint name="HR_knee" range="-150 0"/>
          <geom fromto="0 0 0 0 0 -0.2"/>
          <geom class="paw" pos="0 0 -0.2"/>
        </body>
      </body>
      <body name="Tail" pos="-0.25 0 0.03" euler="0 30 0" childclass="limb">
        <joint name="tail_wag" axis="0 0 1" range="-45 45"/>
        <geom fromto="0 0 0 -0.2 0 0" size="0.015"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="crouch" qpos="0 0 0.3 1 0 0 0  1 -2  1 -2  1 -2  1 -2  0"/>
    <key name="home" qpos="0 0 1 1 0 0 0  0.4 -0.8  0.4 -0.8  0.4 -0.8  0.4 -0.8  0"/>
  </keyframe>
</mujoco>
