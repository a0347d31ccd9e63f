<mujoco model="cube">
  <!-- Precision grasp: a 26 mm wooden toy block (12 g), pinched between thumb and index pads. -->
  <default>
    <default class="object">
      <!--
        Everyday surfaces (painted metal, plastic, paper, wood): friction 0.8. MuJoCo takes the
        larger coefficient of a contact pair, so against the hand the skin's 1.0 applies and
        against the table 0.8. solref/solimp match the finger pads so that the pair's
        stiffness is the hardened one whatever solmix does.
      -->
      <geom condim="3" friction="0.8 0.005 0.0001" solref="0.005 1" solimp="0.95 0.99 0.001"
          rgba="0.9 0.7 0.2 1"/>
    </default>
  </default>

  <worldbody>
    <body name="object">
      <freejoint name="object"/>
      <geom name="cube" class="object" type="box" size="0.013 0.013 0.013" mass="0.012"/>
      <site name="object" type="sphere" size="0.004" rgba="1 1 0 1" group="4"/>
    </body>
  </worldbody>
</mujoco>
