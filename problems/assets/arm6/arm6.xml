<!-- A 6-DOF arm: base yaw (j1, z), shoulder and elbow pitch (j2, j3, y), a roll-pitch-roll wrist
     (j4 z, j5 y, j6 z), capsule links and a two-finger hand. The end-effector site `ee` sits between
     the fingers; its z-axis is the axis of a grasped cup (minus the hand x-axis), so "upright" means
     z_ee = world z with the hand approaching sideways.
     Collision scheme (all scenes in problems/assets): robot geoms contype=2 conaffinity=3, obstacles
     contype=1 conaffinity=2. Parent-child bodies are filtered by MuJoCo; the world-welded base and
     the grandparent pairs of the compact wrist are excluded below. -->
<mujoco>
  <default>
    <default class="arm6">
      <joint type="hinge" damping="1" armature="0.01" limited="true"/>
      <geom contype="2" conaffinity="3" rgba="0.25 0.45 0.8 1" density="500"/>
    </default>
  </default>
  <worldbody>
    <body name="base" childclass="arm6">
      <geom name="base_g" type="cylinder" size="0.09 0.05" pos="0 0 0.05" rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="j1" axis="0 0 1" range="-3.1416 3.1416"/>
        <geom name="link1_g" type="cylinder" size="0.07 0.04" pos="0 0 0.04"/>
        <body name="link2" pos="0 0 0.16">
          <joint name="j2" axis="0 1 0" range="-2.0 2.0"/>
          <geom name="link2_g" type="capsule" fromto="0 0 0 0 0 0.45" size="0.05"/>
          <body name="link3" pos="0 0 0.45">
            <joint name="j3" axis="0 1 0" range="-2.6 2.6"/>
            <geom name="link3_g" type="capsule" fromto="0 0 0 0 0 0.38" size="0.04"/>
            <body name="link4" pos="0 0 0.4">
              <joint name="j4" axis="0 0 1" range="-3.1416 3.1416"/>
              <geom name="link4_g" type="cylinder" size="0.04 0.03" pos="0 0 0.0"/>
              <body name="link5" pos="0 0 0.06">
                <joint name="j5" axis="0 1 0" range="-2.2 2.2"/>
                <geom name="link5_g" type="sphere" size="0.04"/>
                <body name="hand" pos="0 0 0.06">
                  <joint name="j6" axis="0 0 1" range="-3.1416 3.1416"/>
                  <geom name="wrist_g" type="cylinder" size="0.03 0.015" pos="0 0 0.005"/>
                  <geom name="palm_g" type="box" size="0.03 0.065 0.015" pos="0 0 0.045"/>
                  <geom name="finger_l_g" type="box" size="0.02 0.008 0.045" pos="0 0.053 0.105"/>
                  <geom name="finger_r_g" type="box" size="0.02 0.008 0.045" pos="0 -0.053 0.105"/>
                  <site name="ee" pos="0 0 0.105" euler="0 -1.5708 0" size="0.012" rgba="1 0 0 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="base" body2="link1"/>
    <exclude body1="link3" body2="link5"/>
    <exclude body1="link4" body2="hand"/>
  </contact>
</mujoco>
