<!-- Car-Flag: a unit-mass car on a frictionless rail, driven by one motor.
     timestep 1 with the semi-implicit Euler integrator gives exactly
     v' = v + 0.0015 a, x' = x + v' (docs/method.md#car-flag). The speed and position
     limits are applied by the environment each step (envs_mjx/car_flag.py). -->
<mujoco model="car_flag">
  <option timestep="1" integrator="Euler" gravity="0 0 0"/>
  <worldbody>
    <body name="car">
      <joint name="x" type="slide" axis="1 0 0" damping="0" armature="0" limited="false"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="power" joint="x" gear="0.0015" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
