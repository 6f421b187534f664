<!-- A centipede of four segments: a head and three spine segments, each joined to the one before
     by a yaw hinge (spine1..3) and carrying a pair of three-joint legs (swing, lift, bend).
     Written for evogen-dist's tests (Apache-2.0): legs hang from a spine, not from the root. -->
<mujoco model="centipede">
  <compiler angle="degree"/>
  <default>
    <joint damping="0.2"/>
    <geom type="capsule" rgba="0.55 0.35 0.2 1"/>
  </default>
  <worldbody>
    <body name="head" pos="0 0 0.14">
      <freejoint name="root"/>
      <geom type="capsule" fromto="-0.02 0 0 0.1 0 0" size="0.04"/>
      <body name="l0" pos="0 0.04 0">
        <joint name="l0_swing" axis="0 0 1" range="-35 35"/>
        <joint name="l0_lift" axis="1 0 0" range="-40 40"/>
        <geom fromto="0 0 0 0 0.10 0" size="0.02"/>
        <body name="l0_shin" pos="0 0.10 0">
          <joint name="l0_bend" axis="1 0 0" range="-60 60"/>
          <geom fromto="0 0 0 0 0.04 -0.10" size="0.018"/>
        </body>
      </body>
      <body name="r0" pos="0 -0.04 0">
        <joint name="r0_swing" axis="0 0 1" range="-35 35"/>
        <joint name="r0_lift" axis="1 0 0" range="-40 40"/>
        <geom fromto="0 0 0 0 -0.10 0" size="0.02"/>
        <body name="r0_shin" pos="0 -0.10 0">
          <joint name="r0_bend" axis="1 0 0" range="-60 60"/>
          <geom fromto="0 0 0 0 -0.04 -0.10" size="0.018"/>
        </body>
      </body>
      <body name="seg1" pos="-0.12 0 0">
        <joint name="spine1" axis="0 0 1" range="-20 20"/>
        <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.035"/>
        <body name="l1" pos="0 0.04 0">
          <joint name="l1_swing" axis="0 0 1" range="-35 35"/>
          <joint name="l1_lift" axis="1 0 0" range="-40 40"/>
          <geom fromto="0 0 0 0 0.10 0" size="0.02"/>
          <body name="l1_shin" pos="0 0.10 0">
            <joint name="l1_bend" axis="1 0 0" range="-60 60"/>
            <geom fromto="0 0 0 0 0.04 -0.10" size="0.018"/>
          </body>
        </body>
        <body name="r1" pos="0 -0.04 0">
          <joint name="r1_swing" axis="0 0 1" range="-35 35"/>
          <joint name="r1_lift" axis="1 0 0" range="-40 40"/>
          <geom fromto="0 0 0 0 -0.10 0" size="0.02"/>
          <body name="r1_shin" pos="0 -0.10 0">
            <joint name="r1_bend" axis="1 0 0" range="-60 60"/>
            <geom fromto="0 0 0 0 -0.04 -0.10" size="0.018"/>
          </body>
        </body>
        <body name="seg2" pos="-0.12 0 0">
          <joint name="spine2" axis="0 0 1" range="-20 20"/>
          <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.035"/>
          <body name="l2" pos="0 0.04 0">
            <joint name="l2_swing" axis="0 0 1" range="-35 35"/>
            <joint name="l2_lift" axis="1 0 0" range="-40 40"/>
            <geom fromto="0 0 0 0 0.10 0" size="0.02"/>
            <body name="l2_shin" pos="0 0.10 0">
              <joint name="l2_bend" axis="1 0 0" range="-60 60"/>
              <geom fromto="0 0 0 0 0.04 -0.10" size="0.018"/>
            </body>
          </body>
          <body name="r2" pos="0 -0.04 0">
            <joint name="r2_swing" axis="0 0 1" range="-35 35"/>
            <joint name="r2_lift" axis="1 0 0" range="-40 40"/>
            <geom fromto="0 0 0 0 -0.10 0" size="0.02"/>
            <body name="r2_shin" pos="0 -0.10 0">
              <joint name="r2_bend" axis="1 0 0" range="-60 60"/>
              <geom fromto="0 0 0 0 -0.04 -0.10" size="0.018"/>
            </body>
          </body>
          <body name="seg3" pos="-0.12 0 0">
            <joint name="spine3" axis="0 0 1" range="-20 20"/>
            <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.035"/>
            <body name="l3" pos="0 0.04 0">
              <joint name="l3_swing" axis="0 0 1" range="-35 35"/>
              <joint name="l3_lift" axis="1 0 0" range="-40 40"/>
              <geom fromto="0 0 0 0 0.10 0" size="0.02"/>
              <body name="l3_shin" pos="0 0.10 0">
                <joint name="l3_bend" axis="1 0 0" range="-60 60"/>
                <geom fromto="0 0 0 0 0.04 -0.10" size="0.018"/>
              </body>
            </body>
            <body name="r3" pos="0 -0.04 0">
              <joint name="r3_swing" axis="0 0 1" range="-35 35"/>
              <joint name="r3_lift" axis="1 0 0" range="-40 40"/>
              <geom fromto="0 0 0 0 -0.10 0" size="0.02"/>
              <body name="r3_shin" pos="0 -0.10 0">
                <joint name="r3_bend" axis="1 0 0" range="-60 60"/>
                <geom fromto="0 0 0 0 -0.04 -0.10" size="0.018"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
