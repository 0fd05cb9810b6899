<!-- Bumps-2D: the Bumps-1D finger on two hinges (tilt along x and along y) above a 4x4
     grid, and two bumps of different size.

     Numbers (metres, kg) and why:
     - cell 0.06: the big bump's half-width (0.022) plus the deflected tip's offset
       (0.06 sin 0.32 = 0.019) plus the tip radius (0.004) is 0.045 < 0.06, so the tip
       drops off whenever the base leaves a bump's cell.
     - bump1 (the bigger, the target): top at z 0.0387, 2.7 mm above the neutral tip's
       bottom (z 0.036), so the finger settles at acos(0.955) = 0.30 rad on it, beyond
       the reference's outer threshold 0.2. bump2 (smaller): top at z 0.0371, 1.1 mm
       overlap, |theta| about 0.15 rad after the contact's give, between the thresholds
       0.08/0.1 and 0.2.
       Both are wider than their tip offset, so a tip rests on top when the base is
       centred on the cell.
     - as in Bumps-1D the base rides on prescribed slide joints, the bumps are mocap
       bodies, and the hinges' stiffness and damping are set in the model per move
       (envs_mjx/_bumps.py); the finger is always soft in Bumps-2D. Frictionless contacts, no gravity;
       only the tip sphere collides, as in Bumps-1D.
     - hinge axes -y (tilt along x) and +x (tilt along y): a tip trailing behind a move in
       the positive direction reads as a negative angle on either axis. -->
<mujoco model="bumps_2d">
  <option timestep="0.005" gravity="0 0 0" iterations="1" ls_iterations="1"/>
  <!-- bumps collide with the finger only (contype 0), not with each other -->
  <default><geom condim="1" contype="0" conaffinity="1"/></default>
  <worldbody>
    <body name="base" pos="0 0 0.1">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom type="sphere" size="0.005" mass="0.1" contype="0" conaffinity="0"/>
      <body name="finger_x">
        <joint name="tilt_x" type="hinge" axis="0 -1 0" armature="1e-4" damping="0"/>
        <geom type="sphere" size="0.001" mass="0.001" contype="0" conaffinity="0"/>
        <body name="finger">
          <joint name="tilt_y" type="hinge" axis="1 0 0" armature="1e-4" damping="0"/>
          <geom name="finger" type="capsule" fromto="0 0 0 0 0 -0.06" size="0.004" mass="0.01" contype="0" conaffinity="0"/>
          <geom name="tip" type="sphere" pos="0 0 -0.06" size="0.004" mass="0" contype="1"/>
        </body>
      </body>
    </body>
    <body name="bump1" mocap="true" pos="0.0 0 0.01935"><geom type="box" size="0.022 0.022 0.01935"/></body>
    <body name="bump2" mocap="true" pos="0.12 0 0.01855"><geom type="box" size="0.013 0.013 0.01855"/></body>
  </worldbody>
</mujoco>
