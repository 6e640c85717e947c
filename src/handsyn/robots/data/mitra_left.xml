<!-- LEFT Mitra-like hand: mitra.xml mirrored across its x = 0 plane (positions x -> -x, hinge axes (x, -y, -z),
     Euler angles (x, -y, -z)), so the same positive command flexes each digit toward the palm.
     Mitra-like humanoid hand (handsyn): 5 digits, one actuated flexion DoF per digit (the MCP);
     the PIP and DIP of each digit follow the MCP through joint equality constraints, as Mitra's cable-driven
     digits do (Olikkal et al. 2024, sections 2.2 and 6). Palm faces -y; fingers point +z. Units: m, rad. -->
<mujoco model="mitra_left">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <visual><global offwidth="640" offheight="640"/><headlight ambient="0.45 0.45 0.45" diffuse="0.6 0.6 0.6"/></visual>
  <default>
    <joint damping="0.02" armature="0.0005"/>
    <geom type="capsule" rgba="0.82 0.78 0.72 1" density="500" contype="0" conaffinity="0"/>
    <position kp="1.5" kv="0.04"/>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.25 0.27 0.3" rgb2="0.3 0.32 0.36" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="6 6"/>
  </asset>
  <worldbody>
    <light pos="0 -0.6 0.5" dir="0 1 -0.6"/>
    <geom name="floor" type="plane" size="0.5 0.5 0.01" pos="0 0.15 -0.06" zaxis="0 -1 0.3" material="grid"/>
    <camera name="front" pos="0 -0.42 0.1" xyaxes="1 0 0 0 0.15 1"/>
    <body name="palm" pos="0 0 0">
      <geom name="palm" type="box" size="0.042 0.012 0.045" pos="0 0 0.045" rgba="0.7 0.66 0.6 1"/>
      <geom name="forearm" type="cylinder" size="0.028 0.04" pos="0 0 -0.035" rgba="0.35 0.37 0.42 1"/>
      <body name="thumb_base" pos="-0.04 -0.01 0.025" euler="0 -0.75 0">
        <geom fromto="0 0 0 0 0 0.04" size="0.011"/>
        <body name="thumb_proximal" pos="0 0 0.04">
          <joint name="thumb_mcp" axis="1 0.7 0" range="0 1.2"/>
          <geom fromto="0 0 0 0 0 0.032" size="0.0095"/>
          <body name="thumb_distal" pos="0 0 0.032">
            <joint name="thumb_ip" axis="1 0.7 0" range="0 1.2"/>
            <geom fromto="0 0 0 0 0 0.028" size="0.009"/>
            <site name="thumb_tip" pos="0 0 0.028" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="index_base" pos="-0.03 0 0.09">
        <joint name="index_mcp" axis="1 0 0" range="0 1.57"/>
        <geom fromto="0 0 0 0 0 0.045" size="0.0095"/>
        <body name="index_middle" pos="0 0 0.045">
          <joint name="index_pip" axis="1 0 0" range="0 1.57"/>
          <geom fromto="0 0 0 0 0 0.028" size="0.009"/>
          <body name="index_distal" pos="0 0 0.028">
            <joint name="index_dip" axis="1 0 0" range="0 1.2"/>
            <geom fromto="0 0 0 0 0 0.022" size="0.0085"/>
            <site name="index_tip" pos="0 0 0.022" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="middle_base" pos="-0.01 0 0.092">
        <joint name="middle_mcp" axis="1 0 0" range="0 1.57"/>
        <geom fromto="0 0 0 0 0 0.05" size="0.0095"/>
        <body name="middle_middle" pos="0 0 0.05">
          <joint name="middle_pip" axis="1 0 0" range="0 1.57"/>
          <geom fromto="0 0 0 0 0 0.032" size="0.009"/>
          <body name="middle_distal" pos="0 0 0.032">
            <joint name="middle_dip" axis="1 0 0" range="0 1.2"/>
            <geom fromto="0 0 0 0 0 0.024" size="0.0085"/>
            <site name="middle_tip" pos="0 0 0.024" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="ring_base" pos="0.01 0 0.09">
        <joint name="ring_mcp" axis="1 0 0" range="0 1.57"/>
        <geom fromto="0 0 0 0 0 0.046" size="0.009"/>
        <body name="ring_middle" pos="0 0 0.046">
          <joint name="ring_pip" axis="1 0 0" range="0 1.57"/>
          <geom fromto="0 0 0 0 0 0.03" size="0.0085"/>
          <body name="ring_distal" pos="0 0 0.03">
            <joint name="ring_dip" axis="1 0 0" range="0 1.2"/>
            <geom fromto="0 0 0 0 0 0.022" size="0.008"/>
            <site name="ring_tip" pos="0 0 0.022" size="0.004"/>
          </body>
        </body>
      </body>
      <body name="pinky_base" pos="0.03 0 0.085">
        <joint name="pinky_mcp" axis="1 0 0" range="0 1.57"/>
        <geom fromto="0 0 0 0 0 0.036" size="0.0085"/>
        <body name="pinky_middle" pos="0 0 0.036">
          <joint name="pinky_pip" axis="1 0 0" range="0 1.57"/>
          <geom fromto="0 0 0 0 0 0.024" size="0.008"/>
          <body name="pinky_distal" pos="0 0 0.024">
            <joint name="pinky_dip" axis="1 0 0" range="0 1.2"/>
            <geom fromto="0 0 0 0 0 0.02" size="0.0075"/>
            <site name="pinky_tip" pos="0 0 0.02" size="0.004"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="thumb_ip" joint2="thumb_mcp" polycoef="0 1.0 0 0 0"/>
    <joint joint1="index_pip" joint2="index_mcp" polycoef="0 1.0 0 0 0"/>
    <joint joint1="index_dip" joint2="index_mcp" polycoef="0 0.7 0 0 0"/>
    <joint joint1="middle_pip" joint2="middle_mcp" polycoef="0 1.0 0 0 0"/>
    <joint joint1="middle_dip" joint2="middle_mcp" polycoef="0 0.7 0 0 0"/>
    <joint joint1="ring_pip" joint2="ring_mcp" polycoef="0 1.0 0 0 0"/>
    <joint joint1="ring_dip" joint2="ring_mcp" polycoef="0 0.7 0 0 0"/>
    <joint joint1="pinky_pip" joint2="pinky_mcp" polycoef="0 1.0 0 0 0"/>
    <joint joint1="pinky_dip" joint2="pinky_mcp" polycoef="0 0.7 0 0 0"/>
  </equality>
  <actuator>
    <position name="thumb" joint="thumb_mcp" ctrlrange="0 1.2"/>
    <position name="index" joint="index_mcp" ctrlrange="0 1.57"/>
    <position name="middle" joint="middle_mcp" ctrlrange="0 1.57"/>
    <position name="ring" joint="ring_mcp" ctrlrange="0 1.57"/>
    <position name="pinky" joint="pinky_mcp" ctrlrange="0 1.57"/>
  </actuator>
</mujoco>
