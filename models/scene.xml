<!--
  Upright scene: the FESTO gripper on a table, the IMU ball on its seat.
  Keyframes: `rest` (ball on the seat, fingers open) and `grasp` (ball lifted and held by
  the four finger tips, clear of the seat). `grasp` was reached by stepping the actuators
  from `rest` (see docs/model.md), never by placing the fingers.
-->
<mujoco model="festo_gripper_scene">
  <include file="festo_gripper.xml"/>
  <include file="festo_seat.xml"/>
  <include file="ball.xml"/>

  <option timestep="0.004" integrator="implicitfast" cone="elliptic" impratio="3"/>
  <statistic center="0 0 0.08" extent="0.25"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-25" offwidth="1280" offheight="960"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
  </asset>

  <worldbody>
    <light pos="0 0 1.0" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0 0 0.05" pos="0 0 -0.012" type="plane" material="groundplane"
          contype="1" conaffinity="1"/>
    <camera name="front" pos="0.32 -0.32 0.26" xyaxes="0.707 0.707 0 -0.35 0.35 0.87"/>
    <camera name="top" pos="0 0 0.45" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
  <keyframe>
    <key name="rest"
         qpos="3.26863e-34 -0.279609 -0.000117402 -3.87207e-19 -0.279609 -0.000117402 -4.36138e-36 -0.279609 -0.000117402 -3.87207e-19 -0.279609 -0.000117402 -6.6901e-06 -7.45564e-15 0.115316 1 -5.24159e-13 -7.90651e-05 -4.28871e-17"
         qvel="-2.40462e-34 -8.8623e-12 4.67521e-12 -1.12877e-18 -8.86236e-12 4.67522e-12 -7.58231e-36 -8.86234e-12 4.67522e-12 -1.12878e-18 -8.86236e-12 4.67522e-12 8.08897e-11 -1.87064e-12 1.60587e-14 -1.46858e-10 -6.3331e-09 -1.49469e-15"
         act="0 -0.279253 0 0 -0.279253 0 0 -0.279253 0 0 -0.279253 0"
         ctrl="0 -0.279253 0 0 -0.279253 0 0 -0.279253 0 0 -0.279253 0"/>
    <key name="grasp"
         qpos="4.07077e-17 0.0722961 0.707594 8.04713e-06 0.0722882 0.70759 -7.87714e-17 0.0722803 0.707587 -8.04713e-06 0.0722882 0.70759 -3.82609e-07 2.54777e-18 0.134404 1 6.97834e-13 -3.20502e-06 1.00877e-16"
         qvel="-2.55734e-17 0.0183005 0.00787521 -2.26315e-06 0.0183029 0.00787639 3.13008e-17 0.0183053 0.00787756 2.26315e-06 0.0183029 0.00787639 2.07211e-07 -2.55782e-16 0.000756638 7.5543e-15 3.38653e-06 1.50984e-17"
         act="0 0.139626 0.733038 0 0.139626 0.733038 0 0.139626 0.733038 0 0.139626 0.733038"
         ctrl="0 0.139626 0.733038 0 0.139626 0.733038 0 0.139626 0.733038 0 0.139626 0.733038"/>
  </keyframe>
</mujoco>
