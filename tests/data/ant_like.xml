<!-- A gym-"ant"-style creature: degrees, torque motors with gear, fromto capsules, legs in an
     included file, a default class, ankle ranges that exclude the zero pose. -->
<mujoco model="ant like">
  <compiler angle="degree" inertiafromgeom="true"/>
  <option timestep="0.01"/>
  <default>
    <joint limited="true" armature="0.01" damping="0.1"/>
    <geom conaffinity="0" condim="3" density="300" friction="1 0.5 0.5" rgba="0.8 0.6 0.4 1"/>
    <motor ctrllimited="true" ctrlrange="-1 1" gear="30"/>
  </default>
  <worldbody>
    <body name="Torso" pos="0 0 0.75">
      <freejoint name="TorsoFree"/>
      <geom name="TorsoGeom" type="sphere" size="0.2"/>
      <include file="ant_like_legs.xml"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="FrontLeftHip"/>
    <motor joint="FrontLeftKnee"/>
    <motor joint="FrontRightHip"/>
    <motor joint="FrontRightKnee"/>
    <motor joint="BackLeftHip"/>
    <motor joint="BackLeftKnee"/>
    <motor joint="BackRightHip"/>
    <motor joint="BackRightKnee"/>
  </actuator>
  <sensor>
    <jointpos joint="FrontLeftHip"/>
    <framepos objtype="body" objname="Torso"/>
  </sensor>
</mujoco>
