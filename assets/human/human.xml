<!--
  Human (pedestrian): a 70 kg body of revolution on a planar base (slide x, slide y, hinge z).
  Sources: README.md. Collision: a vertical cylinder of radius 0.3 m from 5 mm to 1.7 m above the floor
  (a cylinder, not a capsule, so that the footprint radius holds at the height of small robots too).
  The slides come first, so force_x / force_y are world-frame forces whatever the yaw.
-->
<mujoco model="human">
  <default>
    <default class="human">
      <joint limited="false" armature="0" damping="1"/>
      <motor ctrllimited="true" forcelimited="true" gear="1"/>
      <default class="human_visual">
        <geom contype="0" conaffinity="0" group="2" density="0" rgba="0.55 0.45 0.7 1"/>
      </default>
      <default class="human_collision">
        <geom group="3" density="0"/>
        <default class="human_body">
          <geom type="cylinder" contype="2" conaffinity="2" condim="3" friction="0.5 0.005 0.0001"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="human">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1" damping="0.5"/>
      <!-- solid cylinder r 0.3 m, h 1.695 m, 70 kg -->
      <inertial pos="0 0 0.8525" mass="70" diaginertia="18.334 18.334 3.15"/>
      <geom name="body" class="human_body" size="0.3 0.8475" pos="0 0 0.8525"/>
      <!-- visual: legs, torso, shoulders, head, nose (heading); all inside the 0.3 m cylinder -->
      <geom name="legs_visual" class="human_visual" type="capsule" size="0.14 0.3" pos="0 0 0.45"
            rgba="0.25 0.3 0.45 1"/>
      <geom name="torso_visual" class="human_visual" type="capsule" size="0.17 0.2" pos="0 0 1.12"/>
      <geom name="shoulders_visual" class="human_visual" type="capsule" size="0.07 0.18" pos="0 0 1.38"
            zaxis="0 1 0"/>
      <geom name="head_visual" class="human_visual" type="sphere" size="0.11" pos="0 0 1.58"
            rgba="0.9 0.75 0.6 1"/>
      <geom name="nose_visual" class="human_visual" type="box" size="0.03 0.015 0.015" pos="0.11 0 1.58"
            rgba="0.9 0.3 0.2 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="force_x" joint="slide_x" class="human" ctrlrange="-300 300" forcerange="-300 300"/>
    <motor name="force_y" joint="slide_y" class="human" ctrlrange="-300 300" forcerange="-300 300"/>
    <motor name="torque_yaw" joint="yaw" class="human" ctrlrange="-50 50" forcerange="-50 50"/>
  </actuator>
</mujoco>
