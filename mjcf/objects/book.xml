<mujoco model="book">
  <!--
    Extension grasp: a hardback, 100 mm tall, 120 mm wide, 36 mm thick (300 g, paper's
    0.7 g/cm3), taken by its top edge: the thumb pad on the near cover, the four finger pads on
    the far one (box axes: x through the covers, y across the spine, z up the page). The finger
    pads span 60-70 mm of the cover and the thumb opposes the index: on an 80 mm book the index
    lay 6-12 mm from the side edge, and a wrist 5 mm and 10 degrees off put the index or the
    thumb past it (9 of 20 perturbed failures; perturbed extension 20 -> 27 of 40 at 120 mm).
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
          rgba="0.2 0.35 0.6 1"/>
    </default>
  </default>

  <worldbody>
    <body name="object">
      <freejoint name="object"/>
      <geom name="book" class="object" type="box" size="0.018 0.06 0.05" mass="0.3"/>
      <site name="object" type="sphere" size="0.004" rgba="1 1 0 1" group="4"/>
    </body>
  </worldbody>
</mujoco>
