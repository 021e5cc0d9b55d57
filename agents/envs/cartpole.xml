<!--
  Cart-pole after IsaacGymEnvs' assets/urdf/cartpole.urdf (task: isaacgymenvs/tasks/cartpole.py).

  URDF -> MJCF mapping (the URDF slides along y and hinges about x; here the cart slides along x):
    slider   box 0.03 x 8 x 0.03, fixed           -> static rail geom in the world (no mass, no collision)
    cart     box 0.2 x 0.25 x 0.2, mass 1          -> body "cart", slide joint along +x, unlimited
    pole     box 0.04 x 0.06 x 1.0, mass 1,        -> body "pole", hinge 0.12 m to the side of the cart
             centre of mass 0.47 above the hinge      centre, geom centred 0.47 above the hinge
  * The hinge axis is -y so that the sign convention matches the URDF's: a positive pole angle tilts
    the tip towards the cart's negative direction (URDF: rotation about +x moves +z towards -y).
  * The URDF gives no inertia tensor for the pole; MuJoCo derives it from the box geom
    (about the hinge through the COM: m (0.06^2 + 1.0^2) / 12 = 0.0836 kg m^2).
  * Frictionless, undamped joints, no armature, no contacts (Isaac filters the actor's self-collisions
    and the pole, hinged 2 m up, cannot reach the ground before the episode ends).
  * The URDF's +-4 m slider limit is left out: the task ends the episode at |x| > 3 first.
  * timestep 1/120 s: the task's dt = 1/60 s with 2 substeps (the env calls mj_step twice per step).
  * The actuator is a pure force on the slider, ctrl in newtons, +-400 N (maxEffort in Cartpole.yaml).
-->
<mujoco model="cartpole">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.008333333333333333" gravity="0 0 -9.81" integrator="Euler"/>

  <default>
    <geom contype="0" conaffinity="0"/>
    <joint damping="0" armature="0" frictionloss="0"/>
  </default>

  <worldbody>
    <geom name="rail" type="box" pos="0 0 2" size="4 0.015 0.015" rgba="0.9 0.6 0.2 1"/>
    <body name="cart" pos="0 0 2">
      <joint name="slider" type="slide" axis="1 0 0" limited="false"/>
      <geom name="cart" type="box" size="0.125 0.1 0.1" mass="1" rgba="0.3 0.5 0.7 1"/>
      <body name="pole" pos="0 0.12 0">
        <joint name="hinge" type="hinge" axis="0 -1 0" limited="false"/>
        <geom name="pole" type="box" pos="0 0 0.47" size="0.03 0.02 0.5" mass="1" rgba="0.1 0.1 0.3 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="push" joint="slider" gear="1" ctrllimited="true" ctrlrange="-400 400"/>
  </actuator>
</mujoco>
