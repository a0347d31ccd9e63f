<mujoco model="glovesim_right_hand">
  <!--
    A right human hand of our own design for glovesim: palm, a three-phalanx thumb and four
    three-phalanx fingers, 20 hinge joints named and ordered as glovesim.joints.JOINT_NAMES
    (data-format.md), each driven by a position actuator of the same name.

    Frame of the hand (body "palm"): origin at the wrist crease, +x toward the fingertips,
    +y toward the thumb (radial), +z out of the back of the hand; the palm faces -z.
    Flexion is positive toward the palm, finger abduction positive toward the thumb, thumb
    abduction positive away from the palm (palmar), all in degrees as in the data files.
    Nominal size: an adult hand, 0.19 m from wrist crease to the middle fingertip;
    glovesim.sim.hand scales it to a subject.

    Collision geometry is primitives only (box palm, capsule phalanges) because contacts
    dominate the cost of a grasp (mujoco-notes.md); the same primitives are drawn.
  -->
  <compiler angle="degree" autolimits="true"/>

  <!--
    2 ms step with implicitfast: joint damping and actuator velocity terms are integrated
    implicitly, so light phalanges with stiff position servos stay stable at this step. The
    grasp scenarios run at 5 ms ([physics] timestep_s), where MuJoCo raises any solref time
    constant below two steps to 0.01 s; so the pads, objects and the wrist weld carry 0.01
    themselves, and the 2 ms step solves the same contacts as the 5 ms one (at 0.005 the
    perturbed grid held 145 of 200 grasps at 2 ms against 171 at 5 ms; docs/hand-model.md).
    Elliptic cones with impratio 100 (as LEAP's hand; Menagerie's others use 10): friction is
    made 100 times stiffer than the normal direction, so a held object does not creep.
    Measured over `glovesim evaluate scenarios/ --subjects 20 --seeds 1,2` (5 ms): 139 of 200
    grasps hold at 100, 135 at 30 (and 3.1 mm of penetration), 122 at 10 (the can's median
    slip 4.5 mm against 1.6); 10 would need fewer Newton iterations a step (4.1 against 5.9),
    so it is the honest grip that costs them (noslip_iterations would hold at twice the step
    cost). Solver tolerance, line search and Jacobian stay MuJoCo's defaults: tolerance 1e-5
    to 1e-7 gave more iterations a step, not fewer (the solver stops short and the next step
    starts from a worse warm start), ls_iterations 10 flings the can, ls_tolerance 0.1,
    dense or sparse Jacobians and the Euler integrator were within noise.
    multiccd is off. It acts on the pairs solved by the general convex collider: here the
    can's cylinder against the palm box, the capsules and the table (the boxes and spheres of
    the other objects meet capsules and boxes through analytic colliders, which return several
    contact points anyway). Without it a can lying along the palm's face (a line contact) gets
    one contact point, which in some holds jumps between the two ends of the line every few
    steps (the can rocks on the palm: 5-6 solver iterations a step instead of 1-3; s05's hold
    in benchmarks/sim.py). On, it steadies those holds and the power grasp at the model's 2 ms
    step (27 of 40 hold against 22), but at the scenarios' 5 ms step 63 of 120 against 67
    (seeds 1-6), and the shipped power scenario (the average subject) then drops the can in
    the disturbance test: it stays off until the power grasp is sturdier (docs/hand-model.md).
    MuJoCo's older convex collider (nativeccd off) steadied those holds too but held 60 of 120
    cans at 5 ms and 14 of 40 at 2 ms, with 2.45 mm of penetration: the native one stays.
    Island discovery is switched off: hand and object form one island anyway, and skipping
    the search measured 9 % more steps/s while holding the can.
  -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100">
    <flag multiccd="disable" island="disable"/>
  </option>

  <default>
    <default class="hand">
      <!--
        Human tissue density: masses follow the geometry, so a scaled hand has consistent
        masses (~0.4 kg for the nominal hand) without a second table of numbers.
        Collision bits: world geoms keep MuJoCo's default contype=conaffinity=1. Palm and
        fingers are contype 2 / conaffinity 1|4: they touch the world and the thumb but not
        each other (neighbouring fingers lie side by side and would otherwise be in permanent
        contact at no benefit to any of the five grasps). The thumb is contype 4 /
        conaffinity 1|2: it touches the world, the palm and the fingers.
      -->
      <geom type="capsule" density="1100" contype="2" conaffinity="5" condim="3"
          friction="1 0.005 0.0001" solref="0.01 1" solimp="0.95 0.99 0.001"
          material="skin"/>
      <!--
        Menagerie-scale joint dissipation; armature (reflected inertia of tendons and
        muscle) keeps the servo bandwidth of the gram-scale distal phalanges below the
        step rate. No frictionloss: MuJoCo solves each joint's dry friction as one more
        constraint row, and 20 of them were a third of the rows of a grasp (20 of 62 while
        holding the can) for a dead band of 0.1-0.3 degrees under servos of 1-4 N m/rad;
        the damping dissipates the same energy. Measured: 15-30 % more steps/s holding the
        can, no scenario's outcome changed.
      -->
      <joint type="hinge" axis="0 1 0" damping="0.05" armature="0.001"/>
      <!--
        Position servos: torque = kp * (target - angle). kp in N m / rad; a squeeze of
        10-20 degrees past contact gives fingertip forces of a few newtons, the range of an
        everyday grasp. forcerange is the joint's strength.
      -->
      <position kp="2" dampratio="1" inheritrange="1" forcerange="-2 2"/>
      <site type="sphere" size="0.003" rgba="1 0.3 0.3 1" group="4"/>

      <default class="phalanx"/>
      <default class="pad">
        <!--
          Distal pads: condim 4 adds torsional friction (contact patch of a fingertip, ~5 mm),
          which stops a pinched ball, pen or card from spinning about the line between the
          pads. Skin friction 1.0 (finger pad on glass, plastic, paper: 0.5-1.0 and higher
          when moist). solref 0.01 1 (two steps of the scenarios' 5 ms: the stiffest that step
          allows, and the same at 2 ms) and solimp 0.95-0.99 keep penetration under a
          millimetre at grasp forces.
        -->
        <geom condim="4" rgba="0.88 0.68 0.58 1"/>
      </default>
      <default class="palm">
        <geom type="box" condim="3"/>
      </default>
      <default class="thumb">
        <geom contype="4" conaffinity="3"/>
        <default class="thumb_pad">
          <geom condim="4" rgba="0.88 0.68 0.58 1"/>
        </default>
      </default>
      <default class="tip">
        <site size="0.002"/>
      </default>

      <default class="mcp">
        <joint range="-20 90" damping="0.1"/>
        <position kp="3" forcerange="-3 3"/>
      </default>
      <default class="pip">
        <joint range="0 110"/>
        <position kp="2"/>
      </default>
      <default class="dip">
        <joint range="-10 90" damping="0.03"/>
        <position kp="1" forcerange="-1 1"/>
      </default>
      <default class="abd">
        <joint axis="0 0 1" damping="0.1"/>
        <position kp="2"/>
        <default class="abd_index">
          <joint range="-20 25"/>
        </default>
        <default class="abd_middle">
          <joint range="-20 20"/>
        </default>
        <default class="abd_ring">
          <joint range="-20 20"/>
        </default>
        <default class="abd_little">
          <joint range="-25 25"/>
        </default>
      </default>
      <default class="thumb_abd">
        <joint axis="-0.5448 0.6374 -0.5448" range="-15 80" damping="0.1"/>
        <position kp="4" forcerange="-4 4"/>
      </default>
      <default class="thumb_cmc">
        <joint axis="0.5448 0.5448 -0.6374" range="-20 60" damping="0.1"/>
        <position kp="4" forcerange="-4 4"/>
      </default>
      <default class="thumb_mcp">
        <joint range="-15 80" damping="0.1"/>
        <position kp="3" forcerange="-3 3"/>
      </default>
      <default class="thumb_ip">
        <joint range="-20 90"/>
        <position kp="1.5" forcerange="-1.5 1.5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="skin" rgba="0.93 0.76 0.66 1" specular="0.2" shininess="0.2"/>
  </asset>

  <worldbody>
    <!--
      The arm: a mocap body that a scenario moves; the hand follows through the weld below,
      so it is pushed back by what it touches instead of passing through it.
    -->
    <body name="hand_mocap" mocap="true">
      <site name="hand_mocap" type="box" size="0.01 0.01 0.01" rgba="0.2 0.6 1 0.3" group="5"/>
    </body>
    <body name="palm" childclass="hand" gravcomp="1">
      <!-- gravcomp: the arm and the hand's own muscles carry the hand's weight. -->
      <freejoint name="hand_root"/>
      <site name="palm_center" pos="0.055 0 -0.013"/>
      <site name="grasp_site" pos="0.07 0.0 -0.035"/>
      <geom name="palm" class="palm" size="0.044 0.039 0.012" pos="0.046 -0.002 0"/>
      <geom name="palm_knuckles" class="palm" type="capsule" fromto="0.086 -0.030 0 0.090 0.028 0"
          size="0.012"/>
      <geom name="palm_heel" class="palm" type="capsule"
          fromto="0.01 -0.030 -0.002 0.01 0.022 -0.002" size="0.012"/>
      <geom name="thenar" class="palm" type="capsule"
          fromto="0.020 0.022 -0.006 0.052 0.030 -0.008" size="0.013"/>
      <!--
        The hypothenar eminence: the ulnar heel of the palm stands about 5 mm proud of its
        hollow, as the thenar (9 mm) does on the radial side. The fingers curling round a can
        push it along the palm toward the wrist; with only the thenar in its way the can slid
        past the ulnar heel or turned about the thenar (docs/hand-model.md). mass 0: a shape,
        not more tissue; the palm box's volume already carries the palm's mass.
      -->
      <geom name="hypothenar" class="palm" type="capsule"
          fromto="0.012 -0.027 -0.006 0.040 -0.029 -0.006" size="0.011" mass="0"/>
      <!--
        The thumb. Its carpometacarpal joint sits near the wrist on the radial side; CMC
        flexion turns the metacarpal across the palm about an axis tilted from the palm normal
        and palmar abduction lifts it out of the palm plane about an axis that turns with it.
        The tilts, the base pose and the pronation of the phalanges (-153.8 degrees about the
        thumb's long axis) were fitted by least squares so that the population-mean postures of
        glovesim.subjects bring the thumb pad to the index pad (precision, 28 mm ball), to the
        index and middle pads (tripod, 40 mm ball) and to the side of the index (lateral),
        with the open posture's thumb beside the palm (docs/hand-model.md).
      -->
      <body name="thumb_metacarpal" pos="0.025 0.032 -0.015" euler="23.4 0 33.6"
          childclass="thumb" gravcomp="1">
        <joint name="thumb_cmc" class="thumb_cmc"/>
        <joint name="thumb_abd" class="thumb_abd"/>
        <geom name="thumb_metacarpal" fromto="0 0 0 0.046 0 0" size="0.011"/>
        <body name="thumb_proximal" pos="0.046 0 0" euler="-153.8 0 0" gravcomp="1">
          <joint name="thumb_mcp" class="thumb_mcp"/>
          <geom name="thumb_proximal" fromto="0 0 0 0.032 0 0" size="0.0095"/>
          <body name="thumb_distal" pos="0.032 0 0" gravcomp="1">
            <joint name="thumb_ip" class="thumb_ip"/>
            <geom name="thumb_distal" class="thumb_pad" fromto="0 0 0 0.0195 0 0" size="0.0088"/>
            <site name="thumb_tip" class="tip" pos="0.0195 0 -0.0053"/>
          </body>
        </body>
      </body>
          <body name="index_proximal" pos="0.094 0.026 0" euler="0 0 4" gravcomp="1">
            <joint name="index_abd" class="abd_index"/>
            <joint name="index_mcp" class="mcp"/>
            <geom name="index_proximal" class="phalanx" fromto="0 0 0 0.04 0 0" size="0.0085"/>
            <body name="index_middle" pos="0.04 0 0" gravcomp="1">
              <joint name="index_pip" class="pip"/>
              <geom name="index_middle" class="phalanx" fromto="0 0 0 0.024 0 0" size="0.008"/>
              <body name="index_distal" pos="0.024 0 0" gravcomp="1">
                <joint name="index_dip" class="dip"/>
                <geom name="index_distal" class="pad" fromto="0 0 0 0.0116 0 0" size="0.0074"/>
                <site name="index_tip" class="tip" pos="0.0116 0 -0.0044"/>
              </body>
            </body>
          </body>
          <body name="middle_proximal" pos="0.097 0.007 0" euler="0 0 0" gravcomp="1">
            <joint name="middle_abd" class="abd_middle"/>
            <joint name="middle_mcp" class="mcp"/>
            <geom name="middle_proximal" class="phalanx" fromto="0 0 0 0.045 0 0" size="0.0088"/>
            <body name="middle_middle" pos="0.045 0 0" gravcomp="1">
              <joint name="middle_pip" class="pip"/>
              <geom name="middle_middle" class="phalanx" fromto="0 0 0 0.028 0 0" size="0.0082"/>
              <body name="middle_distal" pos="0.028 0 0" gravcomp="1">
                <joint name="middle_dip" class="dip"/>
                <geom name="middle_distal" class="pad" fromto="0 0 0 0.0124 0 0" size="0.0076"/>
                <site name="middle_tip" class="tip" pos="0.0124 0 -0.0046"/>
              </body>
            </body>
          </body>
          <body name="ring_proximal" pos="0.092 -0.012 0" euler="0 0 -4" gravcomp="1">
            <joint name="ring_abd" class="abd_ring"/>
            <joint name="ring_mcp" class="mcp"/>
            <geom name="ring_proximal" class="phalanx" fromto="0 0 0 0.042 0 0" size="0.0082"/>
            <body name="ring_middle" pos="0.042 0 0" gravcomp="1">
              <joint name="ring_pip" class="pip"/>
              <geom name="ring_middle" class="phalanx" fromto="0 0 0 0.026 0 0" size="0.0077"/>
              <body name="ring_distal" pos="0.026 0 0" gravcomp="1">
                <joint name="ring_dip" class="dip"/>
                <geom name="ring_distal" class="pad" fromto="0 0 0 0.0119 0 0" size="0.0071"/>
                <site name="ring_tip" class="tip" pos="0.0119 0 -0.0043"/>
              </body>
            </body>
          </body>
          <body name="little_proximal" pos="0.083 -0.03 0" euler="0 0 -9" gravcomp="1">
            <joint name="little_abd" class="abd_little"/>
            <joint name="little_mcp" class="mcp"/>
            <geom name="little_proximal" class="phalanx" fromto="0 0 0 0.033 0 0" size="0.0072"/>
            <body name="little_middle" pos="0.033 0 0" gravcomp="1">
              <joint name="little_pip" class="pip"/>
              <geom name="little_middle" class="phalanx" fromto="0 0 0 0.02 0 0" size="0.0067"/>
              <body name="little_distal" pos="0.02 0 0" gravcomp="1">
                <joint name="little_dip" class="dip"/>
                <geom name="little_distal" class="pad" fromto="0 0 0 0.0108 0 0" size="0.0062"/>
                <site name="little_tip" class="tip" pos="0.0108 0 -0.0037"/>
              </body>
            </body>
          </body>

    </body>
  </worldbody>

  <contact>
    <!-- The thumb's base lies inside the thenar eminence and against the index base. -->
    <exclude body1="palm" body2="thumb_metacarpal"/>
    <exclude body1="palm" body2="thumb_proximal"/>
    <exclude body1="thumb_metacarpal" body2="index_proximal"/>
  </contact>

  <equality>
    <!--
      Time constant 0.01 s, two steps of the scenarios' 5 ms (the stiffest that step allows),
      at every step: the thumb pressing a held object with 20 N moves the hand by about 5 mm,
      an arm of about 4 N/mm (a person's arm holds its hand with 0.3-1 N/mm: Mussa-Ivaldi,
      Hogan and Bizzi, J. Neurosci. 5, 1985). At 0.004, the 2 ms step's limit, it moved under
      a millimetre, and the 2 ms and 5 ms steps simulated two different arms.
    -->
    <weld name="wrist" body1="hand_mocap" body2="palm" solref="0.01 1"/>
  </equality>

  <actuator>
    <position name="thumb_ip" joint="thumb_ip" class="thumb_ip"/>
    <position name="thumb_mcp" joint="thumb_mcp" class="thumb_mcp"/>
    <position name="thumb_cmc" joint="thumb_cmc" class="thumb_cmc"/>
    <position name="thumb_abd" joint="thumb_abd" class="thumb_abd"/>
    <position name="index_dip" joint="index_dip" class="dip"/>
    <position name="index_pip" joint="index_pip" class="pip"/>
    <position name="index_mcp" joint="index_mcp" class="mcp"/>
    <position name="index_abd" joint="index_abd" class="abd"/>
    <position name="middle_dip" joint="middle_dip" class="dip"/>
    <position name="middle_pip" joint="middle_pip" class="pip"/>
    <position name="middle_mcp" joint="middle_mcp" class="mcp"/>
    <position name="middle_abd" joint="middle_abd" class="abd"/>
    <position name="ring_dip" joint="ring_dip" class="dip"/>
    <position name="ring_pip" joint="ring_pip" class="pip"/>
    <position name="ring_mcp" joint="ring_mcp" class="mcp"/>
    <position name="ring_abd" joint="ring_abd" class="abd"/>
    <position name="little_dip" joint="little_dip" class="dip"/>
    <position name="little_pip" joint="little_pip" class="pip"/>
    <position name="little_mcp" joint="little_mcp" class="mcp"/>
    <position name="little_abd" joint="little_abd" class="abd"/>
  </actuator>
</mujoco>
