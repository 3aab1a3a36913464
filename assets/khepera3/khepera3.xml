<!--
  Khepera III (K-Team), differential drive. Sources of every number: README.md.

  Frame: the body `base` has its origin at the midpoint of the wheel axle, +x forward, +z up,
  at wheel-radius height above the floor. Positive wheel joint speed drives the robot forward (+x).
  Global options (timestep, integrator, cone, impratio) live in scene.xml / the composed world.
  No angles are used (no euler/axisangle), so the compiler's angle unit does not matter when attached.
-->
<mujoco model="khepera3">
  <default>
    <default class="khepera3">
      <!-- wheel joints: armature = gearbox-reflected rotor inertia, small viscous gearbox loss -->
      <joint type="hinge" axis="0 1 0" armature="1.1e-4" damping="1e-4" frictionloss="0"/>
      <motor ctrllimited="true" forcelimited="true" ctrlrange="-0.057 0.057" forcerange="-0.057 0.057"
             gear="1"/>
      <default class="khepera3_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="khepera3_collision">
        <geom group="3" density="0"/>
        <!-- body: touches other agents' bodies and walls, never the floor -->
        <default class="khepera3_body">
          <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001"/>
        </default>
        <!-- wheels: touch the floor only; a sphere of the wheel radius gives one contact point under the
             axle (no scrubbing between the rim edges when turning); priority makes the wheel, not the
             floor, set friction and condim -->
        <default class="khepera3_wheel">
          <geom type="sphere" contype="1" conaffinity="0" condim="3" priority="1"
                friction="1.0 0.005 0.0001"/>
        </default>
        <!-- casters: frictionless (condim 1 wins over the floor thanks to priority) -->
        <default class="khepera3_caster">
          <geom type="sphere" contype="1" conaffinity="0" condim="1" priority="1" friction="0 0 0"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 0.0212" childclass="khepera3">
      <freejoint name="root"/>
      <!-- 0.69 kg chassis as a solid cylinder r 0.064 m, h 0.065 m centred 0.0375 m above the floor -->
      <inertial pos="0 0 0.0163" mass="0.69" diaginertia="9.495e-4 9.495e-4 1.4131e-3"/>
      <!-- collision: the real footprint, 5 mm to 70 mm above the floor -->
      <geom name="body" class="khepera3_body" size="0.064 0.0325" pos="0 0 0.0163"/>
      <!-- casters 1 mm above the floor when level: the wheels carry the weight, the body rocks onto one -->
      <geom name="front_caster" class="khepera3_caster" size="0.005" pos="0.045 0 -0.0152"/>
      <geom name="rear_caster" class="khepera3_caster" size="0.005" pos="-0.045 0 -0.0152"/>
      <!-- visual -->
      <geom name="shell_visual" class="khepera3_visual" type="cylinder" size="0.064 0.025" pos="0 0 0.0088"
            rgba="0.82 0.82 0.85 1"/>
      <geom name="top_visual" class="khepera3_visual" type="cylinder" size="0.062 0.0075" pos="0 0 0.0413"
            rgba="0.15 0.35 0.15 1"/>
      <geom name="heading_visual" class="khepera3_visual" type="box" size="0.012 0.004 0.001"
            pos="0.045 0 0.0489" rgba="0.9 0.2 0.1 1"/>
      <body name="left_wheel" pos="0 0.0458 0">
        <inertial pos="0 0 0" mass="0.01" diaginertia="1.1536e-6 2.2472e-6 1.1536e-6"/>
        <joint name="left_wheel"/>
        <geom name="left_tire" class="khepera3_wheel" size="0.0212"/>
        <geom name="left_wheel_visual" class="khepera3_visual" type="cylinder" size="0.0212 0.003"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="right_wheel" pos="0 -0.0458 0">
        <inertial pos="0 0 0" mass="0.01" diaginertia="1.1536e-6 2.2472e-6 1.1536e-6"/>
        <joint name="right_wheel"/>
        <geom name="right_tire" class="khepera3_wheel" size="0.0212"/>
        <geom name="right_wheel_visual" class="khepera3_visual" type="cylinder" size="0.0212 0.003"
              zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="left_motor" joint="left_wheel" class="khepera3"/>
    <motor name="right_motor" joint="right_wheel" class="khepera3"/>
  </actuator>
</mujoco>
