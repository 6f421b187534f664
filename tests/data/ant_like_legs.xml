<mujoco>
  <body name="FrontLeftLeg">
    <geom type="capsule" fromto="0 0 0 0.15 0.15 0" size="0.05"/>
    <body pos="0.15 0.15 0">
      <joint name="FrontLeftHip" axis="0 0 1" range="-30 30"/>
      <geom type="capsule" fromto="0 0 0 0.15 0.15 0" size="0.05"/>
      <body pos="0.15 0.15 0">
        <joint name="FrontLeftKnee" axis="-1 1 0" range="30 70"/>
        <geom type="capsule" fromto="0 0 0 0.3 0.3 0" size="0.05"/>
      </body>
    </body>
  </body>
  <body name="FrontRightLeg">
    <geom type="capsule" fromto="0 0 0 0.15 -0.15 0" size="0.05"/>
    <body pos="0.15 -0.15 0">
      <joint name="FrontRightHip" axis="0 0 1" range="-30 30"/>
      <geom type="capsule" fromto="0 0 0 0.15 -0.15 0" size="0.05"/>
      <body pos="0.15 -0.15 0">
        <joint name="FrontRightKnee" axis="-1 -1 0" range="-70 -30"/>
        <geom type="capsule" fromto="0 0 0 0.3 -0.3 0" size="0.05"/>
      </body>
    </body>
  </body>
  <body name="BackLeftLeg">
    <geom type="capsule" fromto="0 0 0 -0.15 0.15 0" size="0.05"/>
    <body pos="-0.15 0.15 0">
      <joint name="BackLeftHip" axis="0 0 1" range="-30 30"/>
      <geom type="capsule" fromto="0 0 0 -0.15 0.15 0" size="0.05"/>
      <body pos="-0.15 0.15 0">
        <joint name="BackLeftKnee" axis="1 1 0" range="-70 -30"/>
        <geom type="capsule" fromto="0 0 0 -0.3 0.3 0" size="0.05"/>
      </body>
    </body>
  </body>
  <body name="BackRightLeg">
    <geom type="capsule" fromto="0 0 0 -0.15 -0.15 0" size="0.05"/>
    <body pos="-0.15 -0.15 0">
      <joint name="BackRightHip" axis="0 0 1" range="-30 30"/>
      <geom type="capsule" fromto="0 0 0 -0.15 -0.15 0" size="0.05"/>
      <body pos="-0.15 -0.15 0">
        <joint name="BackRightKnee" axis="1 -1 0" range="30 70"/>
        <geom type="capsule" fromto="0 0 0 -0.3 -0.3 0" size="0.05"/>
      </body>
    </body>
  </body>
</mujoco>
