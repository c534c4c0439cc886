<!--
  The ball: a 40 mm radius hollow sphere (a 2 mm polyamide shell) with an IMU, a battery and a
  Bluetooth module inside, 100 g in all (docs/model.md); a logo (the target point) on its
  surface at the ball's +z pole and a heading mark on its +x side that fixes the logo's
  orientation. Its mass and inertia come from the <inertial> element alone: every geom is
  massless. Included by the scenes inside a body that carries the free joint.
-->
<mujoco model="imu_ball">
  <default>
    <default class="ball">
      <geom contype="0" conaffinity="0" group="2" mass="0"/>
      <default class="ball_collision">
        <geom type="sphere" size="0.04" contype="1" conaffinity="1" group="3" condim="4"
              friction="1.0 0.003 0.0001" solref="0.008 1" solimp="0.95 0.99 0.001"/>
      </default>
    </default>
  </default>
  <asset>
    <texture name="ball_grid" type="2d" builtin="checker" rgb1="0.95 0.6 0.15" rgb2="0.9 0.9 0.85"
             width="64" height="64"/>
    <material name="ball" texture="ball_grid" texrepeat="4 4" texuniform="false"/>
    <material name="logo" rgba="0.05 0.35 0.8 1"/>
    <material name="heading" rgba="0.85 0.1 0.1 1"/>
  </asset>
  <worldbody>
    <body name="ball" pos="0 0 0.1" childclass="ball">
      <freejoint name="ball_free"/>
      <!-- shell 38 g (2/3 m r^2) + 62 g of electronics near the centre: 5.3e-5 kg m^2 -->
      <inertial pos="0 0 0" mass="0.1" diaginertia="5.3e-5 5.3e-5 5.3e-5"/>
      <!-- visual geoms stay inside the smallest drawn radius (39.5 mm): the IR ray, which sees
           every geom, must read the collision sphere whatever the orientation -->
      <geom name="ball_visual" type="sphere" size="0.039" material="ball"/>
      <geom name="ball_collision" class="ball_collision"/>
      <geom name="logo_visual" type="cylinder" size="0.012 0.0006" pos="0 0 0.0386" material="logo"/>
      <geom name="heading_visual" type="cylinder" size="0.005 0.0006" pos="0.0386 0 0" zaxis="1 0 0"
            material="heading"/>
      <site name="imu" pos="0 0 0" size="0.005" group="4"/>
      <site name="logo" pos="0 0 0.04" size="0.003" group="4"/>
      <site name="heading_mark" pos="0.04 0 0" size="0.003" group="4"/>
    </body>
  </worldbody>

  <sensor>
    <!-- IMU inside the ball (orientation as the IMU's fusion reports it, gyro, accelerometer). -->
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
  </sensor>
</mujoco>
