<!--
  Top-mounted scene: the same gripper hung upside down from a frame 0.30 m above the table,
  the ball hanging in the grasp, as the paper tried such hardware changes in simulation first.
  A support plate (a mocap body, moved only by the experimenter between episodes) holds the
  ball in the open hand for `rest`; in `grasp` it has been lowered away and only the finger
  tips hold the ball. Keyframes were made by stepping the actuators (docs/model.md).
-->
<mujoco model="festo_gripper_top_mounted">
  <include file="festo_gripper_common.xml"/>
  <option timestep="0.004" integrator="implicitfast" cone="elliptic" impratio="3"/>
  <statistic center="0 0 0.2" extent="0.3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-10" offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
    <material name="frame" rgba="0.55 0.55 0.58 1"/>
  </asset>

  <worldbody>
    <light pos="0 0 1.0" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane" contype="1"
          conaffinity="1"/>
    <geom name="mount_beam" type="box" size="0.12 0.02 0.01" pos="0 0 0.322" material="frame"
          contype="0" conaffinity="0" group="2"/>
    <frame pos="0 0 0.30" euler="180 0 0">
      <include file="festo_gripper_body.xml"/>
    </frame>
    <body name="support" mocap="true" pos="0 0 0.1">
      <!-- three pads in a ring, like the upright seat: a sphere on a flat plate would roll off -->
      <geom name="support_1" type="sphere" size="0.006" pos="0.018 0 0" rgba="0.4 0.7 0.4 1"
            contype="1" conaffinity="1" group="3" condim="3"/>
      <geom name="support_2" type="sphere" size="0.006" pos="-0.009 0.0156 0" rgba="0.4 0.7 0.4 1"
            contype="1" conaffinity="1" group="3" condim="3"/>
      <geom name="support_3" type="sphere" size="0.006" pos="-0.009 -0.0156 0" rgba="0.4 0.7 0.4 1"
            contype="1" conaffinity="1" group="3" condim="3"/>
      <geom name="support_visual" type="cylinder" size="0.022 0.003" pos="0 0 -0.006"
            rgba="0.4 0.7 0.4 1" contype="0" conaffinity="0" group="2"/>
    </body>
    <camera name="front" pos="0.34 -0.34 0.2" xyaxes="0.707 0.707 0 -0.1 0.1 0.99"/>
  </worldbody>

  <include file="ball.xml"/>
  <keyframe>
    <key name="rest"
         qpos="1.53593e-18 -0.275654 0.00079836 2.47086e-19 -0.275654 0.00079836 -1.53593e-18 -0.275654 0.00079836 2.16982e-19 -0.275654 0.00079836 -6.77543e-06 5.46508e-18 0.219937 1 1.79206e-14 -0.00024884 -2.55761e-18"
         qvel="1.48213e-20 9.84521e-06 1.50017e-06 2.41357e-19 9.84521e-06 1.50017e-06 -1.48213e-20 9.84521e-06 1.50017e-06 3.46296e-19 9.84521e-06 1.50017e-06 6.3745e-11 -4.28787e-17 5.59999e-15 5.82649e-14 -6.59296e-09 -1.37312e-17"
         act="0 -0.279253 0 0 -0.279253 0 0 -0.279253 0 0 -0.279253 0"
         ctrl="0 -0.279253 0 0 -0.279253 0 0 -0.279253 0 0 -0.279253 0"
         mpos="0 0 0.17767"/>
    <key name="grasp"
         qpos="7.30115e-18 -0.0197538 0.966136 2.22082e-07 -0.0197541 0.966136 -1.04704e-17 -0.0197543 0.966136 -2.22082e-07 -0.0197541 0.966136 -3.94139e-08 -1.2158e-17 0.249889 1 2.00343e-14 -0.000171485 -5.40002e-17"
         qvel="2.6075e-17 0.00159697 0.00041201 -1.18475e-07 0.0015971 0.000412049 -2.59326e-17 0.00159722 0.000412089 1.18475e-07 0.0015971 0.000412049 2.05415e-08 4.19173e-18 0.000214291 -2.86011e-17 5.58858e-07 -2.35242e-20"
         act="0 -3.15578e-116 0.977384 0 -3.15578e-116 0.977384 0 -3.15578e-116 0.977384 0 -3.15578e-116 0.977384"
         ctrl="0 0 0.977384 0 0 0.977384 0 0 0.977384 0 0 0.977384"
         mpos="0 0 0.09767"/>
  </keyframe>
</mujoco>
