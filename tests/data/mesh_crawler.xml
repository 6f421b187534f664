<!-- A crawler with a mesh shell (meshdir), radians, position servos of its own, a tendon motor,
     sensors, and unnamed knee joints. -->
<mujoco model="mesh crawler">
  <compiler angle="radian" meshdir="meshes"/>
  <asset>
    <mesh name="hull" file="hull.obj"/>
  </asset>
  <worldbody>
    <body name="shell" pos="0 0 0.3">
      <freejoint/>
      <geom name="shell" type="mesh" mesh="hull" density="400" rgba="0.3 0.7 0.3 1"/>
      <site name="imu"/>
      <body name="arm_l1" pos="0.15 0.1 0">
        <joint name="l1_swing" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0.08 -0.1" size="0.02"/>
        <body pos="0 0.08 -0.1">
          <joint axis="1 0 0" range="-1 1"/>
          <geom type="capsule" fromto="0 0 0 0 0.02 -0.1" size="0.02"/>
        </body>
      </body>
      <body name="arm_r1" pos="0.15 -0.1 0">
        <joint name="r1_swing" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 -0.08 -0.1" size="0.02"/>
        <body pos="0 -0.08 -0.1">
          <joint axis="-1 0 0" range="-1 1"/>
          <geom type="capsule" fromto="0 0 0 0 -0.02 -0.1" size="0.02"/>
        </body>
      </body>
      <body name="arm_l2" pos="-0.15 0.1 0">
        <joint name="l2_swing" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0.08 -0.1" size="0.02"/>
        <body pos="0 0.08 -0.1">
          <joint axis="1 0 0" range="-1 1"/>
          <geom type="capsule" fromto="0 0 0 0 0.02 -0.1" size="0.02"/>
        </body>
      </body>
      <body name="arm_r2" pos="-0.15 -0.1 0">
        <joint name="r2_swing" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 -0.08 -0.1" size="0.02"/>
        <body pos="0 -0.08 -0.1">
          <joint axis="-1 0 0" range="-1 1"/>
          <geom type="capsule" fromto="0 0 0 0 -0.02 -0.1" size="0.02"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="swing_sum">
      <joint joint="l1_swing" coef="1"/>
      <joint joint="r1_swing" coef="1"/>
    </fixed>
  </tendon>
  <actuator>
    <position joint="l1_swing" kp="5"/>
    <position joint="r1_swing" kp="5"/>
    <motor tendon="swing_sum" gear="2"/>
  </actuator>
  <sensor>
    <accelerometer site="imu"/>
  </sensor>
</mujoco>
