<!-- A robot face for lip-sync and expressions (paper 004 section 5: Nadine's jaw, lips and brows), handsyn's own
     model (no third-party asset). Metres and radians; the face looks along -y (the camera sits in front of it).
     The lips are spatial tendons through sites on the mouth's bodies, so they stretch as the corners move. -->
<mujoco model="handsyn_face">
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 0"/>
  <visual>
    <global offwidth="640" offheight="640"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
  </visual>
  <default>
    <joint damping="0.02" armature="0.0005"/>
    <geom contype="0" conaffinity="0"/>
    <default class="skin"><geom rgba="0.93 0.78 0.66 1"/></default>
    <default class="lip"><site size="0.002" rgba="0.75 0.3 0.3 0"/></default>
  </default>
  <worldbody>
    <light pos="0 -0.6 0.4" dir="0 1 -0.5" diffuse="0.5 0.5 0.5"/>
    <body name="neck" pos="0 0 0">
<inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
      <joint name="head_yaw" type="hinge" axis="0 0 1" range="-0.5 0.5"/>
      <body name="head" pos="0 0 0">
        <joint name="head_pitch" type="hinge" axis="1 0 0" range="-0.35 0.35"/>
        <geom name="skull" class="skin" type="ellipsoid" size="0.075 0.085 0.1" pos="0 0 0.02"/>
        <geom name="nose" class="skin" type="capsule" fromto="0 -0.083 0.035 0 -0.095 0.005" size="0.011"/>
        <geom name="eye_l" type="sphere" size="0.011" pos="0.03 -0.074 0.045" rgba="1 1 1 1"/>
        <geom name="eye_r" type="sphere" size="0.011" pos="-0.03 -0.074 0.045" rgba="1 1 1 1"/>
        <geom name="pupil_l" type="sphere" size="0.005" pos="0.03 -0.084 0.045" rgba="0.15 0.1 0.05 1"/>
        <geom name="pupil_r" type="sphere" size="0.005" pos="-0.03 -0.084 0.045" rgba="0.15 0.1 0.05 1"/>
        <geom name="mouth_inside" type="ellipsoid" size="0.021 0.003 0.014" pos="0 -0.079 -0.042" rgba="0.22 0.04 0.04 1"/>
        <body name="brow_l" pos="0.03 -0.078 0.066">
          <joint name="brow_l_lift" type="slide" axis="0 0 1" range="-0.004 0.008"/>
          <joint name="brow_l_tilt" type="hinge" axis="0 1 0" range="-0.4 0.4"/>
          <geom type="capsule" fromto="-0.014 0 0 0.014 0 0" size="0.0032" rgba="0.3 0.2 0.12 1"/>
        </body>
        <body name="brow_r" pos="-0.03 -0.078 0.066">
          <joint name="brow_r_lift" type="slide" axis="0 0 1" range="-0.004 0.008"/>
          <joint name="brow_r_tilt" type="hinge" axis="0 -1 0" range="-0.4 0.4"/>
          <geom type="capsule" fromto="-0.014 0 0 0.014 0 0" size="0.0032" rgba="0.3 0.2 0.12 1"/>
        </body>
        <body name="lips_front" pos="0 -0.086 -0.03">
<inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
          <joint name="lips_forward" type="slide" axis="0 -1 0" range="0 0.01"/>
          <body name="upper_lip" pos="0 0 0">
<inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
            <joint name="upper_lip" type="slide" axis="0 0 -1" range="-0.004 0.008"/>
            <site name="upper_mid" class="lip" pos="0 0 0"/>
          </body>
          <body name="corner_l" pos="0.022 0.004 -0.002">
<inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
            <joint name="corner_l_out" type="slide" axis="1 0 0" range="-0.012 0.008"/>
            <joint name="corner_l_up" type="slide" axis="0 0 1" range="-0.008 0.008"/>
            <site name="corner_l" class="lip" pos="0 0 0"/>
          </body>
          <body name="corner_r" pos="-0.022 0.004 -0.002">
<inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
            <joint name="corner_r_out" type="slide" axis="-1 0 0" range="-0.012 0.008"/>
            <joint name="corner_r_up" type="slide" axis="0 0 1" range="-0.008 0.008"/>
            <site name="corner_r" class="lip" pos="0 0 0"/>
          </body>
        </body>
        <body name="jaw" pos="0 -0.02 -0.015">
          <joint name="jaw" type="hinge" axis="1 0 0" range="-0.02 0.4"/>
          <geom name="chin" class="skin" type="ellipsoid" size="0.05 0.05 0.03" pos="0 -0.02 -0.055"/>
          <geom name="lower_face" class="skin" type="ellipsoid" size="0.04 0.012 0.02" pos="0 -0.058 -0.042"/>
          <body name="lower_lip" pos="0 -0.066 -0.02">
<inertial pos="0 0 0" mass="0.005" diaginertia="1e-7 1e-7 1e-7"/>
            <joint name="lower_lip" type="slide" axis="0 0 1" range="-0.004 0.01"/>
            <site name="lower_mid" class="lip" pos="0 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <spatial name="upper_lip_line" width="0.0042" rgba="0.72 0.28 0.28 1">
      <site site="corner_l"/><site site="upper_mid"/><site site="corner_r"/>
    </spatial>
    <spatial name="lower_lip_line" width="0.0048" rgba="0.72 0.28 0.28 1">
      <site site="corner_l"/><site site="lower_mid"/><site site="corner_r"/>
    </spatial>
  </tendon>
  <actuator>
    <position name="jaw" joint="jaw" kp="4" kv="0.15" ctrlrange="-0.02 0.4"/>
    <position name="upper_lip" joint="upper_lip" kp="60" kv="1.5" ctrlrange="-0.004 0.008"/>
    <position name="lower_lip" joint="lower_lip" kp="60" kv="1.5" ctrlrange="-0.004 0.01"/>
    <position name="lips_forward" joint="lips_forward" kp="60" kv="1.5" ctrlrange="0 0.01"/>
    <position name="corner_l_out" joint="corner_l_out" kp="60" kv="1.5" ctrlrange="-0.012 0.008"/>
    <position name="corner_r_out" joint="corner_r_out" kp="60" kv="1.5" ctrlrange="-0.012 0.008"/>
    <position name="corner_l_up" joint="corner_l_up" kp="60" kv="1.5" ctrlrange="-0.008 0.008"/>
    <position name="corner_r_up" joint="corner_r_up" kp="60" kv="1.5" ctrlrange="-0.008 0.008"/>
    <position name="brow_l_lift" joint="brow_l_lift" kp="60" kv="1.5" ctrlrange="-0.004 0.008"/>
    <position name="brow_r_lift" joint="brow_r_lift" kp="60" kv="1.5" ctrlrange="-0.004 0.008"/>
    <position name="brow_l_tilt" joint="brow_l_tilt" kp="2" kv="0.08" ctrlrange="-0.4 0.4"/>
    <position name="brow_r_tilt" joint="brow_r_tilt" kp="2" kv="0.08" ctrlrange="-0.4 0.4"/>
    <position name="head_pitch" joint="head_pitch" kp="20" kv="1.5" ctrlrange="-0.35 0.35"/>
    <position name="head_yaw" joint="head_yaw" kp="20" kv="1.5" ctrlrange="-0.5 0.5"/>
  </actuator>
</mujoco>
