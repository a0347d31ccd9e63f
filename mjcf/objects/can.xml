<mujoco model="can">
  <!--
    Power grasp: a 250 ml slim drink can (the energy-drink size: 53 mm across, 134 mm tall;
    Ball's "250 ml slim" can), full: 250 ml of drink (about 260 g) and a 10 g can, 0.27 kg.
    The glove's power posture (Feix "small diameter" / Kamakura "power grip-standard") is a
    tighter wrap than a 66 mm 330 ml can, which it wraps from one side only; around this one
    the fingers reach the far side.
  -->
  <default>
    <default class="object">
      <!--
        Everyday surfaces (painted metal, plastic, paper, wood): friction 0.8. priority 1
        (above the hand's 0, below the table's 2): MuJoCo takes a contact's friction, condim
        and solref/solimp from the geom of higher priority (without priorities, the larger
        friction of the pair: the skin's 1.0 made every object's own friction irrelevant), so
        this friction acts against the skin and a perturbed friction really changes the grip.
        condim 3: the can is wrapped, not pinched, so it needs no torsional friction (the
        pinched objects carry condim 4), and each of its many contacts costs one row less.
        solref/solimp match the finger pads (hardened contacts).
      -->
      <geom condim="3" priority="1" friction="0.8 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"
          rgba="0.75 0.1 0.1 1"/>
    </default>
  </default>

  <worldbody>
    <body name="object">
      <freejoint name="object"/>
      <geom name="can" class="object" type="cylinder" size="0.0265 0.067" mass="0.27"/>
      <site name="object" type="sphere" size="0.004" rgba="1 1 0 1" group="4"/>
    </body>
  </worldbody>
</mujoco>
