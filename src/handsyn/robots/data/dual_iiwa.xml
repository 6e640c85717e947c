<!-- Dual-arm upper body: two KUKA LBR iiwa 14 arms (kinematics, joint ranges: MuJoCo Menagerie
     kuka_iiwa_14/iiwa14.xml, BSD-3-Clause, Copyright 2012-2022 Robot Locomotion Group @ CSAIL; see
     DUAL_IIWA_LICENSE.txt) scaled by 0.55 to a human arm and mounted at the shoulders of a torso, hanging down. Meshes replaced by capsules;
     link offsets, joint axes and ranges are the Menagerie ones. Frame: x forward, y left, z up (m). -->
<mujoco model="dual_iiwa">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.002" gravity="0 0 0"/>
  <default>
    <joint axis="0 0 1" damping="1" armature="0.1"/>
    <position kp="3000" kv="150"/>
    <default class="link"><geom rgba="0.95 0.45 0.1 1" contype="0" conaffinity="0" density="800"/></default>
    <default class="hand"><geom rgba="0.85 0.85 0.85 1" contype="0" conaffinity="0" density="800"/></default>
  </default>
  <visual><global offwidth="960" offheight="720"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.35 0.4" rgb2="0.2 0.25 0.3" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="1.5 0 3" dir="-0.5 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor" contype="0" conaffinity="0"/>
    <geom name="torso" type="box" size="0.11 0.17 0.3" pos="-0.02 0 1.2" rgba="0.3 0.3 0.35 1" contype="0" conaffinity="0"/>
    <geom name="head" type="sphere" size="0.11" pos="-0.02 0 1.68" rgba="0.9 0.75 0.65 1" contype="0" conaffinity="0"/>
    <geom name="pelvis" type="box" size="0.11 0.15 0.12" pos="-0.02 0 0.8" rgba="0.3 0.3 0.35 1" contype="0" conaffinity="0"/>
    <site name="person_hand" pos="0.45 -0.2 1.05" size="0.025" rgba="0.2 0.8 0.3 0.8"/>
    <body name="left_base" pos="0 0.23 1.5" quat="0 1 0 0">
      <geom class="link" type="cylinder" size="0.05 0.04" pos="0 0 0.04"/>
      <body name="left_link1" pos="0 0 0.086625">
        <joint name="left_j1" range="-2.96706 2.96706"/>
        <geom class="link" type="capsule" size="0.04125" fromto="0 0 0 0 0 0.11138"/>
        <body name="left_link2" pos="0 0 0.11138" quat="0 0 1 1">
          <joint name="left_j2" range="-2.0944 2.0944"/>
          <geom class="link" type="capsule" size="0.0385" fromto="0 0 0 0 0.11248 0"/>
          <body name="left_link3" pos="0 0.11248 0" quat="0 0 1 1">
            <joint name="left_j3" range="-2.96706 2.96706"/>
            <geom class="link" type="capsule" size="0.03575" fromto="0 0 0 0 0 0.11853"/>
            <body name="left_link4" pos="0 0 0.11853" quat="1 1 0 0">
              <joint name="left_j4" range="-2.0944 2.0944"/>
              <geom class="link" type="capsule" size="0.033" fromto="0 0 0 0 0.10148 0"/>
              <body name="left_link5" pos="0 0.10148 0" quat="0 0 1 1">
                <joint name="left_j5" range="-2.96706 2.96706"/>
                <geom class="link" type="capsule" size="0.03025" fromto="0 0 0 0 0 0.11853"/>
                <body name="left_link6" pos="0 0 0.11853" quat="1 1 0 0">
                  <joint name="left_j6" range="-2.0944 2.0944"/>
                  <geom class="link" type="capsule" size="0.0275" fromto="0 0 0 0 0.04455 0"/>
                  <body name="left_link7" pos="0 0.04455 0" quat="0 0 1 1">
                    <joint name="left_j7" range="-3.05433 3.05433"/>
                    <geom class="link" type="capsule" size="0.02475" fromto="0 0 0 0 0 0.02475"/>
                    <body name="left_hand" pos="0 0 0.02475">
                      <geom class="hand" type="box" size="0.04 0.015 0.05" pos="0 0 0.05"/>
                      <geom class="hand" type="box" size="0.01 0.012 0.025" pos="0.045 0 0.025"/>
                      <site name="left_palm" pos="0 0 0.06" size="0.012" rgba="1 0.2 0.2 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="right_base" pos="0 -0.23 1.5" quat="0 1 0 0">
      <geom class="link" type="cylinder" size="0.05 0.04" pos="0 0 0.04"/>
      <body name="right_link1" pos="0 0 0.086625">
        <joint name="right_j1" range="-2.96706 2.96706"/>
        <geom class="link" type="capsule" size="0.04125" fromto="0 0 0 0 0 0.11138"/>
        <body name="right_link2" pos="0 0 0.11138" quat="0 0 1 1">
          <joint name="right_j2" range="-2.0944 2.0944"/>
          <geom class="link" type="capsule" size="0.0385" fromto="0 0 0 0 0.11248 0"/>
          <body name="right_link3" pos="0 0.11248 0" quat="0 0 1 1">
            <joint name="right_j3" range="-2.96706 2.96706"/>
            <geom class="link" type="capsule" size="0.03575" fromto="0 0 0 0 0 0.11853"/>
            <body name="right_link4" pos="0 0 0.11853" quat="1 1 0 0">
              <joint name="right_j4" range="-2.0944 2.0944"/>
              <geom class="link" type="capsule" size="0.033" fromto="0 0 0 0 0.10148 0"/>
              <body name="right_link5" pos="0 0.10148 0" quat="0 0 1 1">
                <joint name="right_j5" range="-2.96706 2.96706"/>
                <geom class="link" type="capsule" size="0.03025" fromto="0 0 0 0 0 0.11853"/>
                <body name="right_link6" pos="0 0 0.11853" quat="1 1 0 0">
                  <joint name="right_j6" range="-2.0944 2.0944"/>
                  <geom class="link" type="capsule" size="0.0275" fromto="0 0 0 0 0.04455 0"/>
                  <body name="right_link7" pos="0 0.04455 0" quat="0 0 1 1">
                    <joint name="right_j7" range="-3.05433 3.05433"/>
                    <geom class="link" type="capsule" size="0.02475" fromto="0 0 0 0 0 0.02475"/>
                    <body name="right_hand" pos="0 0 0.02475">
                      <geom class="hand" type="box" size="0.04 0.015 0.05" pos="0 0 0.05"/>
                      <geom class="hand" type="box" size="0.01 0.012 0.025" pos="0.045 0 0.025"/>
                      <site name="right_palm" pos="0 0 0.06" size="0.012" rgba="1 0.2 0.2 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="left_a1" joint="left_j1" ctrlrange="-2.96706 2.96706"/>
    <position name="left_a2" joint="left_j2" ctrlrange="-2.0944 2.0944"/>
    <position name="left_a3" joint="left_j3" ctrlrange="-2.96706 2.96706"/>
    <position name="left_a4" joint="left_j4" ctrlrange="-2.0944 2.0944"/>
    <position name="left_a5" joint="left_j5" ctrlrange="-2.96706 2.96706"/>
    <position name="left_a6" joint="left_j6" ctrlrange="-2.0944 2.0944"/>
    <position name="left_a7" joint="left_j7" ctrlrange="-3.05433 3.05433"/>
    <position name="right_a1" joint="right_j1" ctrlrange="-2.96706 2.96706"/>
    <position name="right_a2" joint="right_j2" ctrlrange="-2.0944 2.0944"/>
    <position name="right_a3" joint="right_j3" ctrlrange="-2.96706 2.96706"/>
    <position name="right_a4" joint="right_j4" ctrlrange="-2.0944 2.0944"/>
    <position name="right_a5" joint="right_j5" ctrlrange="-2.96706 2.96706"/>
    <position name="right_a6" joint="right_j6" ctrlrange="-2.0944 2.0944"/>
    <position name="right_a7" joint="right_j7" ctrlrange="-3.05433 3.05433"/>
  </actuator>
</mujoco>
