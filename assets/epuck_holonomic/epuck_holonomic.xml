<!--
  Holonomic e-puck: the e-puck's body and mass on a planar base (slide x, slide y, hinge z), for the
  paper's perturbation use case ("holonomic robots similar in size to e-puck robots").
  Sources: README.md. The base origin is on the floor under the body's axis; +x is the heading.
  The slides come first in the body, so force_x / force_y act along the world x / y axes whatever the yaw.
  Gravity is orthogonal to all three DOFs and the body never touches the floor (bitmask 2/2).
-->
<mujoco model="epuck_holonomic">
  <default>
    <default class="epuck_holonomic">
      <joint limited="false" armature="0" damping="0.01"/>
      <motor ctrllimited="true" forcelimited="true" gear="1"/>
      <default class="epuck_holonomic_visual">
        <geom contype="0" conaffinity="0" group="2" density="0"/>
      </default>
      <default class="epuck_holonomic_collision">
        <geom group="3" density="0"/>
        <default class="epuck_holonomic_body">
          <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="epuck_holonomic">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="1e-5"/>
      <!-- e-puck: Webots body 0.15 kg (COM 15 mm up, inertia from the proto) plus two 5 g wheels -->
      <inertial pos="0 0 0.0153" mass="0.16" diaginertia="1.0622e-4 8.882e-5 9.557e-5"/>
      <!-- collision: Webots bounding cylinder r 0.037, h 0.045, 2.5 mm to 47.5 mm above the floor -->
      <geom name="body" class="epuck_holonomic_body" size="0.037 0.0225" pos="0 0 0.025"/>
      <geom name="shell_visual" class="epuck_holonomic_visual" type="cylinder" size="0.037 0.0175"
            pos="0 0 0.02" rgba="0.75 0.85 0.8 0.9"/>
      <geom name="top_visual" class="epuck_holonomic_visual" type="cylinder" size="0.035 0.005"
            pos="0 0 0.0425" rgba="0.2 0.55 0.9 1"/>
      <geom name="heading_visual" class="epuck_holonomic_visual" type="box" size="0.008 0.003 0.001"
            pos="0.025 0 0.0485" rgba="0.9 0.2 0.1 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="force_x" joint="slide_x" class="epuck_holonomic" ctrlrange="-1 1" forcerange="-1 1"/>
    <motor name="force_y" joint="slide_y" class="epuck_holonomic" ctrlrange="-1 1" forcerange="-1 1"/>
    <motor name="torque_yaw" joint="yaw" class="epuck_holonomic" ctrlrange="-0.01 0.01"
           forcerange="-0.01 0.01"/>
  </actuator>
</mujoco>
