<!--
  ODRI Bolt, 6-DoF point-foot biped, hand-authored MJCF (primitive geoms only).
  Kinematics: ODRI robot_properties_bolt (200 mm legs). Inertials: hardware CAD table biped_6dof_v1 (20.5.2021),
  total 1.342 kg. Provenance, frames and sign conventions: README.md beside this file.
  Units: SI. Frames: x forward, y left, z up; every joint frame is parallel to the base frame at q = 0.
-->
<mujoco model="bolt">
  <compiler angle="radian" autolimits="true" balanceinertia="false"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal"/>
  <size memory="1M"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.6 0.75" rgb2="0.05 0.07 0.1" width="512"
             height="512"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.25 0.30" rgb2="0.30 0.33 0.38" width="512"
             height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" texuniform="true" reflectance="0.1"/>
    <material name="body" rgba="0.80 0.80 0.82 1"/>
    <material name="module" rgba="0.25 0.25 0.28 1"/>
    <material name="left" rgba="0.20 0.45 0.80 1"/>
    <material name="right" rgba="0.85 0.35 0.25 1"/>
    <material name="foot" rgba="0.10 0.10 0.10 1"/>
  </asset>

  <default>
    <!-- armature: rotor inertia 4.47e-6 kg m^2 reflected through the 9:1 belt drive (x 81) -->
    <joint type="hinge" armature="0.00036207" damping="0" frictionloss="0" limited="true"/>
    <!-- robot geoms collide with the floor only (contype 0, conaffinity 1); leg-leg pairs are listed below -->
    <geom contype="0" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" solref="0.01 1"/>
    <!-- motors: reconfigured per control type by legged_design.control (P, V, T, S) -->
    <motor ctrllimited="false" forcelimited="true" forcerange="-2.7 2.7"/>
    <site group="3" rgba="0.9 0.9 0.1 0.4"/>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 3" dir="0 0 -1" directional="true" diffuse="0.8 0.8 0.8"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0"/>

    <body name="base_link" pos="0 0 0.3374">
      <freejoint name="root"/>
      <inertial pos="-0.00052262 -0.00076382 0.03367157" mass="0.63446156"
                fullinertia="0.00134972 0.00151870 0.00207283 0.00000210 0.00027137 -0.00001110"/>
      <!-- box enclosing the simplified body mesh -->
      <geom name="base" type="box" pos="0.0133 0 0.0287" size="0.0773 0.0821 0.0472" material="body"/>
      <site name="imu" pos="-0.00013 -0.00635 0.0774" size="0.01"/>
      <camera name="track" mode="trackcom" pos="0.6 -0.9 0.15" xyaxes="0.83 0.56 0 -0.1 0.15 0.98"/>

      <!-- left leg (FL_*: the names come from Solo's front legs) -->
      <body name="FL_SHOULDER" pos="0 0.0636 0">
        <joint name="FL_HAA" axis="1 0 0" range="-0.9 0.9"/>
        <inertial pos="0.01708256 -0.00446892 -0.01095830" mass="0.14004265"
                  fullinertia="0.00007443 0.00013847 0.00009002 0.00000148 0.00002154 -0.00001096"/>
        <geom name="FL_shoulder" type="box" pos="0.0287 -0.0058 -0.0168" size="0.0522 0.0203 0.0403"
              material="module"/>
        <body name="FL_UPPER_LEG" pos="0 0.0145 -0.0386">
          <joint name="FL_HFE" axis="0 1 0" range="-1.7 1.7"/>
          <inertial pos="0.00001312 0.01949046 -0.11145002" mass="0.15627530"
                    fullinertia="0.00054578 0.00054759 0.00003216 0 0.00000007 -0.00004703"/>
          <geom name="FL_thigh" type="capsule" fromto="0 0.0234 0 0 0.0234 -0.200" size="0.0185" material="left"/>
          <body name="FL_LOWER_LEG" pos="0 0.0374 -0.200">
            <joint name="FL_KFE" axis="0 1 0" range="-3.4 3.4"/>
            <inertial pos="0.00005422 0.00837604 -0.13202657" mass="0.05746831"
                      fullinertia="0.00035375 0.00036756 0.00001657 0 -0.00000013 -0.00000474"/>
            <geom name="FL_shank" type="capsule" fromto="0 0.009 0 0 0.009 -0.180" size="0.011" material="left"/>
            <!-- point foot: sphere r = 0.016 centred on the FOOT frame, 0.200 below the knee -->
            <geom name="FL_foot" type="sphere" pos="0 0.008 -0.200" size="0.016" material="foot"/>
            <site name="FL_FOOT" pos="0 0.008 -0.200" size="0.018"/>
          </body>
        </body>
      </body>

      <!-- right leg: the mirror image in y; axes are NOT mirrored (same signs as the left leg) -->
      <body name="FR_SHOULDER" pos="0 -0.0636 0">
        <joint name="FR_HAA" axis="1 0 0" range="-0.9 0.9"/>
        <inertial pos="0.01708233 0.00447099 -0.01095846" mass="0.14004412"
                  fullinertia="0.00007442 0.00013848 0.00009001 -0.00000148 0.00002154 0.00001095"/>
        <geom name="FR_shoulder" type="box" pos="0.0287 0.0058 -0.0168" size="0.0522 0.0203 0.0403"
              material="module"/>
        <body name="FR_UPPER_LEG" pos="0 -0.0145 -0.0386">
          <joint name="FR_HFE" axis="0 1 0" range="-1.7 1.7"/>
          <inertial pos="-0.00001312 -0.01949046 -0.11145002" mass="0.15627530"
                    fullinertia="0.00054578 0.00054759 0.00003216 0 -0.00000007 0.00004703"/>
          <geom name="FR_thigh" type="capsule" fromto="0 -0.0234 0 0 -0.0234 -0.200" size="0.0185"
                material="right"/>
          <body name="FR_LOWER_LEG" pos="0 -0.0374 -0.200">
            <joint name="FR_KFE" axis="0 1 0" range="-3.4 3.4"/>
            <inertial pos="-0.00005422 -0.00837604 -0.13202657" mass="0.05746831"
                      fullinertia="0.00035375 0.00036756 0.00001657 0 0.00000013 0.00000474"/>
            <geom name="FR_shank" type="capsule" fromto="0 -0.009 0 0 -0.009 -0.180" size="0.011"
                  material="right"/>
            <geom name="FR_foot" type="sphere" pos="0 -0.008 -0.200" size="0.016" material="foot"/>
            <site name="FR_FOOT" pos="0 -0.008 -0.200" size="0.018"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- the legs can hit each other when the hips adduct; the body-level filter would miss these -->
    <pair geom1="FL_foot" geom2="FR_foot"/>
    <pair geom1="FL_foot" geom2="FR_shank"/>
    <pair geom1="FR_foot" geom2="FL_shank"/>
    <pair geom1="FL_shank" geom2="FR_shank"/>
  </contact>

  <actuator>
    <motor name="FL_HAA" joint="FL_HAA"/>
    <motor name="FL_HFE" joint="FL_HFE"/>
    <motor name="FL_KFE" joint="FL_KFE"/>
    <motor name="FR_HAA" joint="FR_HAA"/>
    <motor name="FR_HFE" joint="FR_HFE"/>
    <motor name="FR_KFE" joint="FR_KFE"/>
  </actuator>

  <sensor>
    <!-- net foot-floor contact force in the world frame: [found, fx, fy, fz] -->
    <contact name="FL_foot_contact" geom1="FL_foot" geom2="floor" data="found force" reduce="netforce"/>
    <contact name="FR_foot_contact" geom1="FR_foot" geom2="floor" data="found force" reduce="netforce"/>
    <!-- termination contacts: body (and hip modules) or thighs on the floor -->
    <contact name="base_contact" body1="base_link" geom2="floor" data="found"/>
    <contact name="FL_shoulder_contact" body1="FL_SHOULDER" geom2="floor" data="found"/>
    <contact name="FR_shoulder_contact" body1="FR_SHOULDER" geom2="floor" data="found"/>
    <contact name="FL_thigh_contact" body1="FL_UPPER_LEG" geom2="floor" data="found"/>
    <contact name="FR_thigh_contact" body1="FR_UPPER_LEG" geom2="floor" data="found"/>
    <!-- foot velocities in the world frame (slip) -->
    <framelinvel name="FL_foot_vel" objtype="site" objname="FL_FOOT"/>
    <framelinvel name="FR_foot_vel" objtype="site" objname="FR_FOOT"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
  </sensor>

  <keyframe>
    <!-- hardware nominal pose: HFE = pi/4, KFE = -pi/2, feet on the floor (HAA axis 0.3374 m above it) -->
    <key name="nominal" qpos="0 0 0.3374 1 0 0 0  0 0.785398 -1.570796  0 0.785398 -1.570796"/>
    <!-- balanced standing pose (CoM above the feet): HFE = 0.8636, KFE = -pi/2 -->
    <key name="stand" qpos="0 0 0.3366 1 0 0 0  0 0.8636 -1.570796  0 0.8636 -1.570796"/>
  </keyframe>
</mujoco>
