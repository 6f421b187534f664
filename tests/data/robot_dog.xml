<!-- A legged-robot-style dog in the manner of robot description files: radians with
     autolimits, nested default classes, a heavy box trunk with an inertial element, three
     joints per leg named <leg>_hip_joint / _thigh_joint / _calf_joint (abduction about x,
     then two pitch joints about y), torque motors with ctrlrange, and a "home" keyframe
     with bent knees. Legs are listed FR, FL, RR, RL, as such files do. -->
<mujoco model="robot dog">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <default class="dog">
      <geom friction="1.0" margin="0.001" rgba="0.25 0.25 0.28 1"/>
      <joint damping="0.5" armature="0.01" frictionloss="0.1"/>
      <motor ctrlrange="-20 20"/>
      <default class="abduction">
        <joint axis="1 0 0" range="-0.8 0.8"/>
      </default>
      <default class="hip">
        <joint axis="0 1 0" range="-1.5 3.4"/>
      </default>
      <default class="knee">
        <joint axis="0 1 0" range="-2.7 -0.9"/>
      </default>
      <default class="link">
        <geom type="capsule" size="0.022"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.025" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 4" dir="0 0 -1"/>
    <body name="trunk" pos="0 0 0.45" childclass="dog">
      <inertial pos="0 0 0" mass="6.0" diaginertia="0.02 0.06 0.07"/>
      <freejoint name="root"/>
      <geom type="box" size="0.19 0.06 0.05" rgba="0.85 0.85 0.8 1"/>
      <geom type="box" pos="0.2 0 0.02" size="0.03 0.05 0.035" rgba="0.2 0.2 0.2 1"/>
      <body name="FR_hip" pos="0.18 -0.05 0">
        <inertial pos="0 0 0" mass="0.6" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="FR_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.035 0.02" quat="1 1 0 0"/>
        <body name="FR_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0006"/>
          <joint name="FR_thigh_joint" class="hip"/>
          <geom class="link" fromto="0 0 0 0 0 -0.2"/>
          <body name="FR_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.002 0.002 0.00006"/>
            <joint name="FR_calf_joint" class="knee"/>
            <geom class="link" fromto="0 0 0 0 0 -0.2" size="0.015"/>
            <geom name="FR" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="FL_hip" pos="0.18 0.05 0">
        <inertial pos="0 0 0" mass="0.6" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="FL_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.035 0.02" quat="1 1 0 0"/>
        <body name="FL_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0006"/>
          <joint name="FL_thigh_joint" class="hip"/>
          <geom class="link" fromto="0 0 0 0 0 -0.2"/>
          <body name="FL_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.002 0.002 0.00006"/>
            <joint name="FL_calf_joint" class="knee"/>
            <geom class="link" fromto="0 0 0 0 0 -0.2" size="0.015"/>
            <geom name="FL" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.18 -0.05 0">
        <inertial pos="0 0 0" mass="0.6" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="RR_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.035 0.02" quat="1 1 0 0"/>
        <body name="RR_thigh" pos="0 -0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0006"/>
          <joint name="RR_thigh_joint" class="hip"/>
          <geom class="link" fromto="0 0 0 0 0 -0.2"/>
          <body name="RR_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.002 0.002 0.00006"/>
            <joint name="RR_calf_joint" class="knee"/>
            <geom class="link" fromto="0 0 0 0 0 -0.2" size="0.015"/>
            <geom name="RR" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.18 0.05 0">
        <inertial pos="0 0 0" mass="0.6" diaginertia="0.0004 0.0006 0.0004"/>
        <joint name="RL_hip_joint" class="abduction"/>
        <geom type="cylinder" size="0.035 0.02" quat="1 1 0 0"/>
        <body name="RL_thigh" pos="0 0.08 0">
          <inertial pos="0 0 -0.03" mass="0.9" diaginertia="0.005 0.005 0.0006"/>
          <joint name="RL_thigh_joint" class="hip"/>
          <geom class="link" fromto="0 0 0 0 0 -0.2"/>
          <body name="RL_calf" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.002 0.002 0.00006"/>
            <joint name="RL_calf_joint" class="knee"/>
            <geom class="link" fromto="0 0 0 0 0 -0.2" size="0.015"/>
            <geom name="RL" class="foot" pos="0 0 -0.2"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor class="dog" name="FR_hip" joint="FR_hip_joint"/>
    <motor class="dog" name="FR_thigh" joint="FR_thigh_joint"/>
    <motor class="dog" name="FR_calf" joint="FR_calf_joint"/>
    <motor class="dog" name="FL_hip" joint="FL_hip_joint"/>
    <motor class="dog" name="FL_thigh" joint="FL_thigh_joint"/>
    <motor class="dog" name="FL_calf" joint="FL_calf_joint"/>
    <motor class="dog" name="RR_hip" joint="RR_hip_joint"/>
    <motor class="dog" name="RR_thigh" joint="RR_thigh_joint"/>
    <motor class="dog" name="RR_calf" joint="RR_calf_joint"/>
    <motor class="dog" name="RL_hip" joint="RL_hip_joint"/>
    <motor class="dog" name="RL_thigh" joint="RL_thigh_joint"/>
    <motor class="dog" name="RL_calf" joint="RL_calf_joint"/>
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0.3 1 0 0 0
                           0 0.8 -1.6  0 0.8 -1.6  0 0.8 -1.6  0 0.8 -1.6"/>
  </keyframe>
</mujoco>
