<!-- One KUKA LBR iiwa 14 arm (kinematics and joint ranges: MuJoCo Menagerie kuka_iiwa_14/iiwa14.xml,
     BSD-3-Clause, Copyright 2012-2022 Robot Locomotion Group @ CSAIL; see DUAL_IIWA_LICENSE.txt) scaled by 0.6,
     capsules instead of meshes, a two-finger parallel gripper, on a table with three parts (mocap bodies: moved
     kinematically, carried while gripped) and a fixture. -->
<mujoco model="assembly_arm">
  <compiler angle="radian" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.002"/>
  <default>
    <joint axis="0 0 1" damping="1" armature="0.1"/>
    <position kp="3000" kv="150"/>
    <default class="link"><geom rgba="0.95 0.45 0.1 1" contype="0" conaffinity="0" density="500"/></default>
    <default class="finger"><geom rgba="0.85 0.85 0.85 1" contype="0" conaffinity="0" density="500"/></default>
  </default>
  <visual><global offwidth="960" offheight="720"/></visual>
  <asset><texture name="grid" type="2d" builtin="checker" rgb1="0.3 0.35 0.4" rgb2="0.2 0.25 0.3" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8"/></asset>
  <worldbody>
    <light pos="0.5 0 2.5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor"/>
    <geom name="table" type="box" size="0.45 0.6 0.02" pos="0.35 0 0.73" rgba="0.55 0.4 0.25 1"/>
    <geom name="fixture" type="box" size="0.05 0.05 0.01" pos="0.45 -0.25 0.76" rgba="0.3 0.3 0.8 1"/>
    <body name="base" pos="0 0 0.75" gravcomp="1">
      <geom class="link" type="cylinder" size="0.06 0.045" pos="0 0 0.045"/>
      <body name="link1" pos="0 0 0.0945" gravcomp="1">
        <joint name="j1" range="-2.96706 2.96706"/>
        <geom class="link" type="capsule" size="0.045" fromto="0 0 0 0 0 0.1215"/>
        <body name="link2" pos="0 0 0.1215" quat="0 0 1 1" gravcomp="1">
          <joint name="j2" range="-2.0944 2.0944"/>
          <geom class="link" type="capsule" size="0.042" fromto="0 0 0 0 0.1227 0"/>
          <body name="link3" pos="0 0.1227 0" quat="0 0 1 1" gravcomp="1">
            <joint name="j3" range="-2.96706 2.96706"/>
            <geom class="link" type="capsule" size="0.039" fromto="0 0 0 0 0 0.1293"/>
            <body name="link4" pos="0 0 0.1293" quat="1 1 0 0" gravcomp="1">
              <joint name="j4" range="-2.0944 2.0944"/>
              <geom class="link" type="capsule" size="0.036" fromto="0 0 0 0 0.1107 0"/>
              <body name="link5" pos="0 0.1107 0" quat="0 0 1 1" gravcomp="1">
                <joint name="j5" range="-2.96706 2.96706"/>
                <geom class="link" type="capsule" size="0.033" fromto="0 0 0 0 0 0.1293"/>
                <body name="link6" pos="0 0 0.1293" quat="1 1 0 0" gravcomp="1">
                  <joint name="j6" range="-2.0944 2.0944"/>
                  <geom class="link" type="capsule" size="0.03" fromto="0 0 0 0 0.0486 0"/>
                  <body name="link7" pos="0 0.0486 0" quat="0 0 1 1" gravcomp="1">
                    <joint name="j7" range="-3.05433 3.05433"/>
                    <geom class="link" type="capsule" size="0.027" fromto="0 0 0 0 0 0.027"/>
                    <body name="hand" pos="0 0 0.027" gravcomp="1">
                      <geom class="finger" type="box" size="0.05 0.02 0.012" pos="0 0 0.012"/>
                      <site name="grip" pos="0 0 0.07" size="0.008" rgba="1 0.2 0.2 1"/>
                      <body name="finger_l" pos="0 0 0.024" gravcomp="1"><joint name="finger_l" type="slide" axis="1 0 0" range="0 0.04"/>
                        <geom class="finger" type="box" size="0.006 0.012 0.035" pos="0.008 0 0.035"/></body>
                      <body name="finger_r" pos="0 0 0.024" gravcomp="1"><joint name="finger_r" type="slide" axis="-1 0 0" range="0 0.04"/>
                        <geom class="finger" type="box" size="0.006 0.012 0.035" pos="-0.008 0 0.035"/></body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="part0" pos="0.45 0.15 0.77" mocap="true"><geom type="box" size="0.02 0.02 0.02" rgba="0.9 0.2 0.2 1" contype="0" conaffinity="0"/></body>
    <body name="part1" pos="0.45 0.25 0.77" mocap="true"><geom type="box" size="0.02 0.02 0.02" rgba="0.2 0.8 0.3 1" contype="0" conaffinity="0"/></body>
    <body name="part2" pos="0.45 0.35 0.77" mocap="true"><geom type="box" size="0.02 0.02 0.02" rgba="0.95 0.85 0.2 1" contype="0" conaffinity="0"/></body>
  </worldbody>
  <equality><joint joint1="finger_r" joint2="finger_l"/></equality>
  <actuator>
    <position name="a1" joint="j1" ctrlrange="-2.96706 2.96706"/>
    <position name="a2" joint="j2" ctrlrange="-2.0944 2.0944"/>
    <position name="a3" joint="j3" ctrlrange="-2.96706 2.96706"/>
    <position name="a4" joint="j4" ctrlrange="-2.0944 2.0944"/>
    <position name="a5" joint="j5" ctrlrange="-2.96706 2.96706"/>
    <position name="a6" joint="j6" ctrlrange="-2.0944 2.0944"/>
    <position name="a7" joint="j7" ctrlrange="-3.05433 3.05433"/>
    <position name="gripper" joint="finger_l" ctrlrange="0 0.04" kp="200" kv="10"/>
  </actuator>
</mujoco>
