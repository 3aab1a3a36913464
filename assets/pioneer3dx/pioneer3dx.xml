<!--
  Pioneer 3-DX (Adept MobileRobots), differential drive with a rear caster. Sources: README.md.

  Frame: the body `base` has its origin at the midpoint of the wheel axle, +x forward, +z up, at
  wheel-radius height above the floor. The axle is 4.25 cm ahead of the footprint's centre (as on the
  real robot), so the enclosing circle about the axle (spec radius 0.2994 m) is set by the rear corners.
  Positive wheel joint speed drives the robot forward (+x).
  Footprint: a rounded rectangle 0.485 m x 0.381 m, corner radius 0.12 m = two boxes + four cylinders,
  from 5 mm to 0.217 m above the floor (so that small robots cannot slip under it).
  Global options (timestep, integrator, cone, impratio) live in scene.xml / the composed world.
-->
<mujoco model="pioneer3dx">
  <default>
    <default class="pioneer3dx">
      <joint type="hinge" axis="0 1 0" armature="5e-3" damping="5e-3" frictionloss="0"/>
      <motor ctrllimited="true" forcelimited="true" ctrlrange="-2 2" forcerange="-2 2" gear="1"/>
      <default class="pioneer3dx_visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.7 0.1 0.1 1"/>
      </default>
      <default class="pioneer3dx_collision">
        <geom group="3" density="0"/>
        <default class="pioneer3dx_body">
          <geom contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001"/>
        </default>
        <!-- wheels: touch the floor only; a sphere of the wheel radius gives one contact point under the
             axle (no scrubbing between the rim edges when turning); priority makes the wheel, not the
             floor, set friction and condim -->
        <default class="pioneer3dx_wheel">
          <geom type="sphere" contype="1" conaffinity="0" condim="3" priority="1"
                friction="1.0 0.005 0.0001"/>
        </default>
        <default class="pioneer3dx_caster">
          <geom type="sphere" contype="1" conaffinity="0" condim="1" priority="1" friction="0 0 0"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.0975" childclass="pioneer3dx">
      <freejoint name="root"/>
      <!-- chassis 6.73 kg (Webots, centre of mass 6 cm behind and above the axle) + 0.27 kg caster -->
      <inertial pos="-0.06 0 0.06" mass="7.0" diaginertia="0.1109 0.1634 0.2219"/>
      <!-- collision footprint (z from -0.0925 to 0.1195 relative to the axle) -->
      <geom name="body_long" class="pioneer3dx_body" type="box" size="0.2425 0.0705 0.106"
            pos="-0.0425 0 0.0135"/>
      <geom name="body_wide" class="pioneer3dx_body" type="box" size="0.1225 0.1905 0.106"
            pos="-0.0425 0 0.0135"/>
      <geom name="body_front_left" class="pioneer3dx_body" type="cylinder" size="0.12 0.106"
            pos="0.08 0.0705 0.0135"/>
      <geom name="body_front_right" class="pioneer3dx_body" type="cylinder" size="0.12 0.106"
            pos="0.08 -0.0705 0.0135"/>
      <geom name="body_rear_left" class="pioneer3dx_body" type="cylinder" size="0.12 0.106"
            pos="-0.165 0.0705 0.0135"/>
      <geom name="body_rear_right" class="pioneer3dx_body" type="cylinder" size="0.12 0.106"
            pos="-0.165 -0.0705 0.0135"/>
      <!-- frictionless rear caster, r 4 cm, under the rear of the chassis -->
      <geom name="caster" class="pioneer3dx_caster" size="0.04" pos="-0.2 0 -0.0575"/>
      <!-- visual: chassis (body of the same rounded rectangle, lifted 6 cm), top plate, caster -->
      <geom name="chassis_long_visual" class="pioneer3dx_visual" type="box" size="0.2425 0.0705 0.0735"
            pos="-0.0425 0 0.0285"/>
      <geom name="chassis_wide_visual" class="pioneer3dx_visual" type="box" size="0.1225 0.1905 0.0735"
            pos="-0.0425 0 0.0285"/>
      <geom name="chassis_fl_visual" class="pioneer3dx_visual" type="cylinder" size="0.12 0.0735"
            pos="0.08 0.0705 0.0285"/>
      <geom name="chassis_fr_visual" class="pioneer3dx_visual" type="cylinder" size="0.12 0.0735"
            pos="0.08 -0.0705 0.0285"/>
      <geom name="chassis_rl_visual" class="pioneer3dx_visual" type="cylinder" size="0.12 0.0735"
            pos="-0.165 0.0705 0.0285"/>
      <geom name="chassis_rr_visual" class="pioneer3dx_visual" type="cylinder" size="0.12 0.0735"
            pos="-0.165 -0.0705 0.0285"/>
      <geom name="top_plate_visual" class="pioneer3dx_visual" type="cylinder" size="0.2 0.0035"
            pos="-0.021 0 0.1055" rgba="0.1 0.1 0.1 1"/>
      <geom name="caster_visual" class="pioneer3dx_visual" type="sphere" size="0.04" pos="-0.2 0 -0.0575"
            rgba="0.2 0.2 0.2 1"/>
      <geom name="heading_visual" class="pioneer3dx_visual" type="box" size="0.04 0.01 0.002"
            pos="0.13 0 0.111" rgba="0.95 0.85 0.1 1"/>
      <body name="left_wheel" pos="0 0.165 0">
        <inertial pos="0 0 0" mass="1.0" diaginertia="2.5646e-3 4.7531e-3 2.5646e-3"/>
        <joint name="left_wheel"/>
        <geom name="left_tire" class="pioneer3dx_wheel" size="0.0975"/>
        <geom name="left_wheel_visual" class="pioneer3dx_visual" type="cylinder" size="0.0975 0.02375"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.165 0">
        <inertial pos="0 0 0" mass="1.0" diaginertia="2.5646e-3 4.7531e-3 2.5646e-3"/>
        <joint name="right_wheel"/>
        <geom name="right_tire" class="pioneer3dx_wheel" size="0.0975"/>
        <geom name="right_wheel_visual" class="pioneer3dx_visual" type="cylinder" size="0.0975 0.02375"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_motor" joint="left_wheel" class="pioneer3dx"/>
    <motor name="right_motor" joint="right_wheel" class="pioneer3dx"/>
  </actuator>
</mujoco>
