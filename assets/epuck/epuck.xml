<!--
  e-puck (GCtronic / EPFL), differential drive. Sources: README.md.

  Frame: the body `base` has its origin at the midpoint of the wheel axle, +x forward, +z up, at
  wheel-radius height above the floor. Positive wheel joint speed drives the robot forward (+x).
  The real e-puck rests on its two wheels and slides on its base plate; here two frictionless spheres
  play the sliding supports. Global options live in scene.xml / the composed world.
-->
<mujoco model="epuck">
  <default>
    <default class="epuck">
      <joint type="hinge" axis="0 1 0" armature="1.2e-5" damping="1e-5" frictionloss="0"/>
      <motor ctrllimited="true" forcelimited="true" ctrlrange="-0.01 0.01" forcerange="-0.01 0.01"
             gear="1"/>
      <default class="epuck_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="epuck_collision">
        <geom group="3" density="0"/>
        <default class="epuck_body">
          <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001"/>
        </default>
        <!-- wheels: touch the floor only; a sphere of the wheel radius gives one contact point under the
             axle (no scrubbing between the rim edges when turning); priority makes the wheel, not the
             floor, set friction and condim -->
        <default class="epuck_wheel">
          <geom type="sphere" contype="1" conaffinity="0" condim="3" priority="1"
                friction="1.0 0.005 0.0001"/>
        </default>
        <default class="epuck_caster">
          <geom type="sphere" contype="1" conaffinity="0" condim="1" priority="1" friction="0 0 0"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.0205" childclass="epuck">
      <freejoint name="root"/>
      <!-- Webots E-puck.proto: 0.15 kg, centre of mass 15 mm above the floor, inertia from the proto -->
      <inertial pos="0 0 -0.0055" mass="0.15" diaginertia="9.78585e-5 8.64333e-5 8.74869e-5"/>
      <!-- collision: Webots bounding cylinder r 0.037, h 0.045, 2.5 mm to 47.5 mm above the floor -->
      <geom name="body" class="epuck_body" size="0.037 0.0225" pos="0 0 0.0045"/>
      <!-- supports 0.5 mm above the floor when level: the wheels carry the weight -->
      <geom name="front_support" class="epuck_caster" size="0.003" pos="0.025 0 -0.017"/>
      <geom name="rear_support" class="epuck_caster" size="0.003" pos="-0.025 0 -0.017"/>
      <geom name="shell_visual" class="epuck_visual" type="cylinder" size="0.037 0.0175" pos="0 0 -0.0005"
            rgba="0.75 0.85 0.8 0.9"/>
      <geom name="top_visual" class="epuck_visual" type="cylinder" size="0.035 0.005" pos="0 0 0.022"
            rgba="0.2 0.7 0.3 1"/>
      <geom name="heading_visual" class="epuck_visual" type="box" size="0.008 0.003 0.001"
            pos="0.025 0 0.028" rgba="0.9 0.2 0.1 1"/>
      <body name="left_wheel" pos="0 0.0265 0">
        <inertial pos="0 0 0" mass="0.005" diaginertia="5.357e-7 1.0506e-6 5.357e-7"/>
        <joint name="left_wheel"/>
        <geom name="left_tire" class="epuck_wheel" size="0.0205"/>
        <geom name="left_wheel_visual" class="epuck_visual" type="cylinder" size="0.0205 0.0025"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.0265 0">
        <inertial pos="0 0 0" mass="0.005" diaginertia="5.357e-7 1.0506e-6 5.357e-7"/>
        <joint name="right_wheel"/>
        <geom name="right_tire" class="epuck_wheel" size="0.0205"/>
        <geom name="right_wheel_visual" class="epuck_visual" type="cylinder" size="0.0205 0.0025"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_motor" joint="left_wheel" class="epuck"/>
    <motor name="right_motor" joint="right_wheel" class="epuck"/>
  </actuator>
</mujoco>
