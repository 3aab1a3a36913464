<!--
  Dynamic obstacle: a holonomic disc on a planar base (slide x, slide y, hinge z). Sources: README.md.
  Its radius is chosen when composed: before compiling, the world sets size[0] of the geoms `body` and
  `visual` to the radius (e.g. via mujoco.MjSpec: spec.geom("body").size[0] = r). The body geom carries
  the mass through its `mass` attribute, so the compiler recomputes the inertia for the new radius and
  the total mass stays 0.16 kg unless the world also sets spec.geom("body").mass.
  The slides come first, so force_x / force_y are world-frame forces whatever the yaw.
-->
<mujoco model="obstacle">
  <default>
    <default class="obstacle">
      <joint limited="false" armature="0" damping="0.01"/>
      <motor ctrllimited="true" forcelimited="true" gear="1"/>
      <default class="obstacle_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="obstacle_collision">
        <geom group="3"/>
        <default class="obstacle_body">
          <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="obstacle">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="1e-5"/>
      <!-- default radius 0.037 m (e-puck sized), 2.5 mm to 50 mm above the floor -->
      <geom name="body" class="obstacle_body" size="0.037 0.02375" pos="0 0 0.02625" mass="0.16"/>
      <geom name="visual" class="obstacle_visual" type="cylinder" size="0.037 0.02375" pos="0 0 0.02625"
            rgba="0.85 0.45 0.1 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="force_x" joint="slide_x" class="obstacle" ctrlrange="-2 2" forcerange="-2 2"/>
    <motor name="force_y" joint="slide_y" class="obstacle" ctrlrange="-2 2" forcerange="-2 2"/>
    <motor name="torque_yaw" joint="yaw" class="obstacle" ctrlrange="-0.01 0.01" forcerange="-0.01 0.01"/>
  </actuator>
</mujoco>
