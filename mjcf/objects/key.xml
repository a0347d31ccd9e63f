<mujoco model="key">
  <!--
    Lateral grasp: a car key, its 8 mm plastic head held between the thumb pad and the side of
    the index (20 g).
  -->
  <default>
    <default class="object">
      <!--
        Everyday surfaces (painted metal, plastic, paper, wood): friction 0.8. priority 1
        (above the hand's 0, below the table's 2): MuJoCo takes a contact's friction, condim
        and solref/solimp from the geom of higher priority (without priorities, the larger
        friction of the pair: the skin's 1.0 made every object's own friction irrelevant), so
        this friction acts against the skin and a perturbed friction really changes the grip.
        condim 4 keeps the pads' torsional friction (a pinched ball does not spin about the
        line between the pads). solref/solimp match the finger pads (hardened contacts).
      -->
      <geom condim="4" priority="1" friction="0.8 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"
          rgba="0.15 0.15 0.18 1"/>
    </default>
  </default>

  <worldbody>
    <body name="object">
      <freejoint name="object"/>
      <geom name="key_head" class="object" type="box" size="0.016 0.012 0.004" mass="0.015"/>
      <geom name="key_blade" class="object" type="box" size="0.016 0.004 0.0012" pos="0.032 0 0"
          mass="0.005" rgba="0.75 0.75 0.78 1"/>
      <site name="object" type="sphere" size="0.004" rgba="1 1 0 1" group="4"/>
    </body>
  </worldbody>
</mujoco>
