<!-- The mobile robot of the handover: a square base on two slide joints (world x and y; q[6], q[7])
     with a mast and a tray. Site `tray` is where the centre of a handed-over object sits (5 mm above
     the tray surface, at the object's half height 0.05). Its geoms follow the robot collision scheme
     (contype=2 conaffinity=3), so it collides with the arm and with obstacles. -->
<mujoco>
  <default>
    <default class="mobile">
      <joint type="slide" damping="1" limited="true"/>
      <geom contype="2" conaffinity="3" rgba="0.3 0.65 0.35 1" density="500"/>
    </default>
  </default>
  <worldbody>
    <body name="mobile" childclass="mobile">
      <joint name="base_x" axis="1 0 0" range="0.35 1.2"/>
      <joint name="base_y" axis="0 1 0" range="-0.9 0.9"/>
      <geom name="mobile_base_g" type="box" pos="0 0 0.14" size="0.18 0.18 0.08"/>
      <geom name="mobile_mast_g" type="cylinder" pos="0 0 0.3" size="0.03 0.09"/>
      <geom name="mobile_tray_g" type="box" pos="0 0 0.4" size="0.12 0.12 0.01" rgba="0.8 0.8 0.3 1"/>
      <site name="tray" pos="0 0 0.465" size="0.012" rgba="0 1 0 1"/>
    </body>
  </worldbody>
</mujoco>
