<mujoco model="glovesim_right_hand scene">
  <!--
    The hand at a table. Objects for the grasps (mjcf/objects/) are attached in code by
    glovesim.sim.hand.build_scene at the pose a scenario file gives, so one scene serves all
    five grasps and a scenario can move the object without a new XML file.
    The table top is at z = 0.72 m; the hand starts above it.
  -->
  <include file="hand.xml"/>

  <statistic extent="0.4" center="0.45 0 0.8"/>

  <visual>
    <!-- Small shadow map and no reflections: offscreen rendering on the CPU stays fast. -->
    <quality shadowsize="1024"/>
    <global azimuth="150" elevation="-25" offwidth="1280" offheight="720"/>
    <headlight diffuse="0.5 0.5 0.5" ambient="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.45 0.6 0.75" rgb2="0.1 0.12 0.15"
        width="256" height="1536"/>
    <texture type="2d" name="floor" builtin="checker" mark="edge" rgb1="0.25 0.28 0.3"
        rgb2="0.2 0.22 0.25" markrgb="0.6 0.6 0.6" width="256" height="256"/>
    <material name="floor" texture="floor" texuniform="true" texrepeat="4 4"/>
    <material name="table" rgba="0.55 0.42 0.3 1"/>
  </asset>

  <default>
    <default class="furniture">
      <!-- Wood: friction 0.5 against the objects standing on it and the hand (priority 2: the
        table's friction rules its contacts, as the objects' rule theirs with the hand). -->
      <geom type="box" friction="0.5 0.005 0.0001" condim="3" priority="2" material="table"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="0.3 -0.4 1.8" dir="0.1 0.3 -1" directional="true" castshadow="true"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="floor"/>
    <body name="table" pos="0.45 0 0">
      <!--
        The board is drawn; its top face collides as a plane. MuJoCo's plane-cylinder collider
        puts a standing can on three points of its rim; against a box the general convex
        collider gives it one point, which wandered over the can's base while it stood
        untouched, the can rocking a few tenths of a degree (docs/hand-model.md).
      -->
      <geom name="table_board" class="furniture" size="0.4 0.5 0.015" pos="0 0 0.705"
          contype="0" conaffinity="0"/>
      <geom name="table_top" class="furniture" type="plane" size="0.4 0.5 0.01" pos="0 0 0.72"
          rgba="0 0 0 0"/>
      <geom name="table_leg_1" class="furniture" size="0.02 0.02 0.345" pos="0.36 0.46 0.345"
          contype="0" conaffinity="0"/>
      <geom name="table_leg_2" class="furniture" size="0.02 0.02 0.345" pos="-0.36 0.46 0.345"
          contype="0" conaffinity="0"/>
      <geom name="table_leg_3" class="furniture" size="0.02 0.02 0.345" pos="0.36 -0.46 0.345"
          contype="0" conaffinity="0"/>
      <geom name="table_leg_4" class="furniture" size="0.02 0.02 0.345" pos="-0.36 -0.46 0.345"
          contype="0" conaffinity="0"/>
    </body>
    <camera name="front" pos="0.95 -0.35 1.05" xyaxes="0.35 0.94 0 -0.35 0.13 0.93"/>
  </worldbody>
</mujoco>
