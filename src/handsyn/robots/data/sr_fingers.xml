<!-- Two supernumerary robotic fingers on a wrist mount (after Wu and Asada, paper 001 section II): a robotic thumb
     RT (50 + 50 + 70 mm) and a robotic finger RF (50 + 50 + 90 mm), 3 revolute DoF each, Dynamixel AX-12A sized
     links; proximal joints 300 deg of travel, the other two 200 deg. Units: m, rad. -->
<mujoco model="sr_fingers">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <visual><global offwidth="640" offheight="640"/><headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/></visual>
  <default>
    <joint damping="0.05" armature="0.002"/>
    <geom contype="0" conaffinity="0" density="800"/>
    <default class="servo"><geom type="box" size="0.016 0.02 0.025" rgba="0.15 0.15 0.17 1"/></default>
    <default class="link"><geom type="capsule" size="0.009" rgba="0.85 0.55 0.2 1"/></default>
    <position kp="6" kv="0.2"/>
  </default>
  <worldbody>
    <light pos="0 -0.6 0.6" dir="0 1 -0.8"/>
    <camera name="front" pos="0 -0.55 0.12" xyaxes="1 0 0 0 0.2 1"/>
    <body name="mount" pos="0 0 0">
      <geom name="wrist_cuff" type="cylinder" size="0.035 0.03" rgba="0.4 0.42 0.48 1"/>
      <geom name="plate" type="box" size="0.05 0.02 0.004" pos="0 0 0.034" rgba="0.5 0.5 0.55 1"/>
      <body name="rt_base" pos="0.04 0 0.04" euler="0 0.5 0">
        <joint name="rt_j1" axis="0 0 1" range="-2.618 2.618"/>
        <geom class="servo" pos="0 0 0.025"/>
        <body name="rt_link2" pos="0 0 0.05">
          <joint name="rt_j2" axis="1 0 0" range="-1.745 1.745"/>
          <geom class="servo" pos="0 0 0.025"/>
          <body name="rt_link3" pos="0 0 0.05">
            <joint name="rt_j3" axis="1 0 0" range="-1.745 1.745"/>
            <geom class="link" fromto="0 0 0 0 0 0.07"/>
            <site name="rt_tip" pos="0 0 0.07" size="0.005"/>
          </body>
        </body>
      </body>
      <body name="rf_base" pos="-0.04 0 0.04" euler="0 -0.3 0">
        <joint name="rf_j1" axis="0 0 1" range="-2.618 2.618"/>
        <geom class="servo" pos="0 0 0.025"/>
        <body name="rf_link2" pos="0 0 0.05">
          <joint name="rf_j2" axis="1 0 0" range="-1.745 1.745"/>
          <geom class="servo" pos="0 0 0.025"/>
          <body name="rf_link3" pos="0 0 0.05">
            <joint name="rf_j3" axis="1 0 0" range="-1.745 1.745"/>
            <geom class="link" fromto="0 0 0 0 0 0.09"/>
            <site name="rf_tip" pos="0 0 0.09" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="rt_j1" joint="rt_j1" ctrlrange="-2.618 2.618"/>
    <position name="rt_j2" joint="rt_j2" ctrlrange="-1.745 1.745"/>
    <position name="rt_j3" joint="rt_j3" ctrlrange="-1.745 1.745"/>
    <position name="rf_j1" joint="rf_j1" ctrlrange="-2.618 2.618"/>
    <position name="rf_j2" joint="rf_j2" ctrlrange="-1.745 1.745"/>
    <position name="rf_j3" joint="rf_j3" ctrlrange="-1.745 1.745"/>
  </actuator>
</mujoco>
