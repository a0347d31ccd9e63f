<mujoco model="book">
  <!--
    Extension grasp: a hardback, 100 x 80 x 36 mm (250 g), taken by its top edge:
    the thumb pad on the near cover, the four finger pads on the far one (box axes: x through
    the covers, y across the spine, z up the page).
  -->
  <default>
    <default class="object">
      <!--
        Everyday surfaces (painted metal, plastic, paper, wood): friction 0.8. MuJoCo takes the
        larger coefficient of a contact pair, so against the hand the skin's 1.0 applies and
        against the table 0.8. solref/solimp match the finger pads so that the pair's
        stiffness is the hardened one whatever solmix does.
      -->
      <geom condim="3" friction="0.8 0.005 0.0001" solref="0.005 1" solimp="0.95 0.99 0.001"
          rgba="0.2 0.35 0.6 1"/>
    </default>
  </default>

  <worldbody>
    <body name="object">
      <freejoint name="object"/>
      <geom name="book" class="object" type="box" size="0.018 0.04 0.05" mass="0.25"/>
      <site name="object" type="sphere" size="0.004" rgba="1 1 0 1" group="4"/>
    </body>
  </worldbody>
</mujoco>
