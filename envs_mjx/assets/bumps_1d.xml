<!-- Bumps-1D: a gripper base moved cell by cell above a rail, a compliant finger on a
     hinge below it, and two box bumps the finger collides with.

     Numbers (metres, kg) and why:
     - cell 0.05: a bump's half-width (0.018) plus the deflected tip's horizontal offset
       (0.06 sin 0.24 = 0.0146) plus the tip radius (0.004) is 0.0366 < 0.05, so a tip
       resting on a bump always drops off when the base moves one cell away, and a
       neutral finger one cell from a bump clears it by 0.028.
     - finger: capsule of length 0.06 and radius 0.004 hanging from the hinge at z 0.1;
       its neutral tip bottom (z 0.036) sits 1.8 mm below a bump's top (z 0.0378), so a
       soft finger that rides onto a bump settles at |theta| = acos(0.97) = 0.24 rad,
       beyond the reference thresholds (-0.11 left, 0.15 right) with margin.
     - the base rides on slide joints whose positions the environment prescribes each
       substep (MJX does not carry a mocap body's children along), the bumps are mocap
       bodies moved by the environment (envs_mjx/_bumps.py), and the hinge's stiffness and damping (soft or hard)
       are set in the model per move, so one model serves both stiffnesses (damping="0" here is overridden).
     - frictionless contacts (condim 1): the tip slides over a bump instead of sticking.
     - armature 1e-4 on the hinge; the hard spring (5 N m/rad, omega 211 rad/s) stays stable
       at dt 0.005 because it is integrated linearly implicitly (envs_mjx/_bumps.py).
     - only the tip sphere collides (the rod is visual), and one solver iteration suffices
       for the single contact.
     - the hinge axis is -y, so a tip trailing to the left (arriving from the left)
       reads as a negative angle. -->
<mujoco model="bumps_1d">
  <option timestep="0.005" gravity="0 0 0" iterations="1" ls_iterations="1"/>
  <!-- bumps collide with the finger only (contype 0), not with each other -->
  <default><geom condim="1" contype="0" conaffinity="1"/></default>
  <worldbody>
    <body name="base" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom type="sphere" size="0.005" mass="0.1" contype="0" conaffinity="0"/>
      <body name="finger">
        <joint name="hinge" type="hinge" axis="0 -1 0" armature="1e-4" damping="0"/>
        <geom name="finger" type="capsule" fromto="0 0 0 0 0 -0.06" size="0.004" mass="0.01" contype="0" conaffinity="0"/>
        <geom name="tip" type="sphere" pos="0 0 -0.06" size="0.004" mass="0" contype="1"/>
      </body>
    </body>
    <body name="bump1" mocap="true" pos="0.2 0 0.0189"><geom type="box" size="0.018 0.02 0.0189"/></body>
    <body name="bump2" mocap="true" pos="0.5 0 0.0189"><geom type="box" size="0.018 0.02 0.0189"/></body>
  </worldbody>
</mujoco>
