<!--
  FESTO gripper, shared part: defaults, materials, actuators and sensors. The kinematic tree
  is in festo_gripper_body.xml so that a scene can mount it in any frame.
  FESTO four-finger pneumatic learning gripper (dimensions chosen, see docs/model.md).
  Four fingers mounted crosswise on a socket, three position-controlled pneumatic actors each:
  actor 1 lateral (left/right), actor 2 swing (forward/backward), actor 3 bend (bend/stretch).
  Angles in degrees (MJCF default) except where the compiler says otherwise.
  This file holds the gripper only; scene*.xml add the ball, the world and the keyframes.
-->
<mujoco model="festo_gripper_common">
  <compiler angle="degree" autolimits="true"/>

  <default>
    <default class="festo">
      <joint type="hinge" damping="0.06" armature="0.0005" frictionloss="0.002"/>
      <!-- Pneumatic bellows: position loop with a first-order lag on the target
           (timeconst 0.05 s) and a soft, bounded force (0.6 N m). -->
      <position kp="2.0" timeconst="0.05" forcerange="-0.6 0.6" inheritrange="1"/>
      <geom contype="0" conaffinity="0" group="2" material="polyamide"/>
      <site group="4" rgba="1 0.2 0.2 1" size="0.002"/>
      <default class="lateral">
        <joint axis="-1 0 0" range="-14 14"/>
      </default>
      <default class="swing">
        <joint axis="0 1 0" range="-16 16"/>
      </default>
      <default class="bend">
        <joint axis="0 1 0" range="0 56"/>
      </default>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
      <default class="collision">
        <geom contype="1" conaffinity="1" group="3" rgba="0.5 0.5 0.9 0.5" condim="3"
              friction="0.6 0.005 0.0001" solref="0.008 1" solimp="0.95 0.99 0.001"/>
        <default class="tip">
          <!-- Soft silicone tip: compliant contact, high friction, torsional friction
               (condim 4) so the ball can be twisted as well as rolled. -->
          <geom type="sphere" size="0.011" condim="4" friction="1.0 0.003 0.0001"
                solref="0.01 1" solimp="0.9 0.95 0.003" priority="1" material="silicone"
                rgba="0.1 0.1 0.1 1"/>
        </default>
        <default class="link">
          <geom type="capsule" size="0.008"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="polyamide" rgba="0.92 0.92 0.9 1"/>
    <material name="bellows" rgba="0.15 0.45 0.85 1"/>
    <material name="silicone" rgba="0.08 0.08 0.08 1"/>
    <material name="socket" rgba="0.3 0.3 0.32 1"/>
  </asset>


  <!-- Fingers never touch each other or the socket in the working range; only the ball
       collides with them. -->
  <contact>
    <exclude body1="socket" body2="finger1_proximal"/>
    <exclude body1="socket" body2="finger2_proximal"/>
    <exclude body1="socket" body2="finger3_proximal"/>
    <exclude body1="socket" body2="finger4_proximal"/>
  </contact>

  <actuator>
    <position name="finger1_lateral" joint="finger1_lateral" class="festo"/>
    <position name="finger1_swing" joint="finger1_swing" class="festo"/>
    <position name="finger1_bend" joint="finger1_bend" class="festo"/>
    <position name="finger2_lateral" joint="finger2_lateral" class="festo"/>
    <position name="finger2_swing" joint="finger2_swing" class="festo"/>
    <position name="finger2_bend" joint="finger2_bend" class="festo"/>
    <position name="finger3_lateral" joint="finger3_lateral" class="festo"/>
    <position name="finger3_swing" joint="finger3_swing" class="festo"/>
    <position name="finger3_bend" joint="finger3_bend" class="festo"/>
    <position name="finger4_lateral" joint="finger4_lateral" class="festo"/>
    <position name="finger4_swing" joint="finger4_swing" class="festo"/>
    <position name="finger4_bend" joint="finger4_bend" class="festo"/>
  </actuator>

  <sensor>
    <!-- Magnetic encoders on every actor. -->
    <jointpos name="encoder_finger1_lateral" joint="finger1_lateral"/>
    <jointpos name="encoder_finger1_swing" joint="finger1_swing"/>
    <jointpos name="encoder_finger1_bend" joint="finger1_bend"/>
    <jointpos name="encoder_finger2_lateral" joint="finger2_lateral"/>
    <jointpos name="encoder_finger2_swing" joint="finger2_swing"/>
    <jointpos name="encoder_finger2_bend" joint="finger2_bend"/>
    <jointpos name="encoder_finger3_lateral" joint="finger3_lateral"/>
    <jointpos name="encoder_finger3_swing" joint="finger3_swing"/>
    <jointpos name="encoder_finger3_bend" joint="finger3_bend"/>
    <jointpos name="encoder_finger4_lateral" joint="finger4_lateral"/>
    <jointpos name="encoder_finger4_swing" joint="finger4_swing"/>
    <jointpos name="encoder_finger4_bend" joint="finger4_bend"/>
    <!-- Infrared distance unit in the socket, looking up at the ball's underside. -->
    <rangefinder name="ir_height" site="ir_sensor" cutoff="0.3"/>
  </sensor>
</mujoco>
