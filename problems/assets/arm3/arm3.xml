<!-- A 3-DOF arm: base yaw (j1, about z) and two pitch joints (j2, j3, about y), capsule links.
     Included by the scenes of this folder. Collision scheme of every scene in problems/assets:
     robot geoms contype=2 conaffinity=3 (they meet each other and the obstacles), obstacle geoms
     contype=1 conaffinity=2 (they meet the robot only). Geoms of one body, and parent-child bodies,
     never collide; the world-welded base is excluded from link1 by hand. -->
<mujoco>
  <default>
    <default class="arm3">
      <joint type="hinge" damping="1" armature="0.01" limited="true"/>
      <geom contype="2" conaffinity="3" rgba="0.85 0.55 0.2 1" density="500"/>
    </default>
  </default>
  <worldbody>
    <body name="base" childclass="arm3">
      <geom name="base_g" type="cylinder" size="0.1 0.05" pos="0 0 0.05" rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="j1" axis="0 0 1" range="-3.1416 3.1416"/>
        <geom name="link1_g" type="cylinder" size="0.06 0.05" pos="0 0 0.05"/>
        <body name="link2" pos="0 0 0.15">
          <joint name="j2" axis="0 1 0" range="-2.0 2.0"/>
          <geom name="link2_g" type="capsule" fromto="0 0 0 0 0 0.5" size="0.04"/>
          <body name="link3" pos="0 0 0.5">
            <joint name="j3" axis="0 1 0" range="-2.6 2.6"/>
            <geom name="link3_g" type="capsule" fromto="0 0 0 0 0 0.4" size="0.035"/>
            <geom name="tip_g" type="sphere" pos="0 0 0.42" size="0.03" rgba="0.2 0.5 0.9 1"/>
            <site name="ee" pos="0 0 0.45" size="0.015" rgba="1 0 0 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude body1="base" body2="link1"/>
    <exclude body1="link1" body2="link3"/>
  </contact>
</mujoco>
