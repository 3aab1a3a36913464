<!--
  Khepera III, planar variant: the same robot without wheel-floor contact, for large teams.
  Sources of every number and what this variant loses: README.md ("Planar variant").

  A planar base (slide x, slide y, hinge yaw; no gravity work, no floor contact). The wheels are not
  bodies: covmj.physics.actuation turns the two wheel-motor torques into a forward force (τl + τr)/r and
  a yaw torque (τr − τl) L / (2 r), and adds the tyres' lateral grip as a force that cancels the sideways
  velocity within one physics step, bounded by μ m g (numeric `lateral_grip`). The wheels' reflected
  rotor inertia and gearbox loss are the slides' and the hinge's armature and damping, so forward and
  yaw dynamics match the wheeled model's.

  Frame: the body `base` has its origin on the floor under the wheel-axle midpoint, +x forward, +z up.
  The slides come first in the body, so force_x / force_y act along the world x / y axes whatever the yaw.
-->
<mujoco model="khepera3_planar">
  <default>
    <default class="khepera3_planar">
      <joint limited="false"/>
      <motor ctrllimited="true" forcelimited="true" gear="1"/>
      <default class="khepera3_planar_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="khepera3_planar_body">
        <!-- body: touches other agents' bodies and walls, never the floor (bitmask 2/2, as the wheeled model) -->
        <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001" group="3"
              density="0"/>
      </default>
    </default>
  </default>

  <custom>
    <!-- μ m g: tyre friction 1.0 (the wheeled model's) times the robot's weight 0.71 kg × 9.81 m/s² (N) -->
    <numeric name="lateral_grip" data="6.965"/>
  </custom>

  <worldbody>
    <body name="base" childclass="khepera3_planar">
      <!-- armature: 2 J_w / r² along the slides and 2 J_w (L / 2r)² about yaw, J_w = wheel armature +
           spin inertia = 1.1225e-4 kg m²; damping: the wheel joints' 1e-4 N m s/rad the same way -->
      <joint name="slide_x" type="slide" axis="1 0 0" armature="0.4995" damping="0.445"/>
      <joint name="slide_y" type="slide" axis="0 1 0" armature="0.4995" damping="0.445"/>
      <joint name="yaw" type="hinge" axis="0 0 1" armature="1.0477e-3" damping="9.334e-4"/>
      <!-- 0.69 kg chassis + two 0.01 kg wheels; yaw inertia = chassis 1.4131e-3 + wheels 4.43e-5 -->
      <inertial pos="0 0 0.037" mass="0.71" diaginertia="9.94e-4 9.5e-4 1.4574e-3"/>
      <!-- collision: the wheeled model's body cylinder, 5 mm to 70 mm above the floor -->
      <geom name="body" class="khepera3_planar_body" size="0.064 0.0325" pos="0 0 0.0375"/>
      <!-- visual: the shell and the heading mark only; every geom, visual or not, costs broadphase time
           (1000 robots, CPU per 2 ms step: 5 visual geoms 1.03 ms, 1 of them 0.66 ms, none 0.53 ms) -->
      <geom name="shell_visual" class="khepera3_planar_visual" type="cylinder" size="0.064 0.025" pos="0 0 0.03"
            rgba="0.82 0.82 0.85 1"/>
      <geom name="heading_visual" class="khepera3_planar_visual" type="box" size="0.012 0.004 0.001"
            pos="0.045 0 0.0561" rgba="0.9 0.2 0.1 1"/>
    </body>
  </worldbody>

  <actuator>
    <!-- ranges hold the drive (2 × 0.057 / 0.0212 = 5.38 N, 0.246 N m) plus the lateral grip (6.97 N) -->
    <motor name="force_x" joint="slide_x" class="khepera3_planar" ctrlrange="-9 9" forcerange="-9 9"/>
    <motor name="force_y" joint="slide_y" class="khepera3_planar" ctrlrange="-9 9" forcerange="-9 9"/>
    <motor name="torque_yaw" joint="yaw" class="khepera3_planar" ctrlrange="-0.25 0.25"
           forcerange="-0.25 0.25"/>
  </actuator>
</mujoco>
