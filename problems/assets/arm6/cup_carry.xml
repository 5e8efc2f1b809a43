<!-- The cup-carry problem: two shelves, left (y > 0) and right (y < 0), open towards the robot. A cup waits on the left shelf's lower board and must be carried upright
     to the right shelf's lower board. The cup itself is added per stage in problems/cup_carry.py
     (in the world before the grasp, on the hand while carried, in the world after the place). -->
<mujoco model="cup_carry">
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <include file="arm6.xml"/>
  <default>
    <default class="obstacle">
      <geom contype="1" conaffinity="2" rgba="0.6 0.45 0.3 1"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="2 -2 3" dir="-1 1 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1" contype="1" conaffinity="2"/>
    <body name="shelf_left" childclass="obstacle" pos="0.6 0.6 0">
      <geom name="shelf_left_low" type="box" pos="0 0 0.39" size="0.2 0.22 0.01"/>
      <geom name="shelf_left_high" type="box" pos="0 0 0.72" size="0.2 0.22 0.01"/>
      <geom name="shelf_left_back" type="box" pos="0.21 0 0.45" size="0.01 0.22 0.45"/>
      <geom name="shelf_left_leg" type="box" pos="0.1 0 0.19" size="0.1 0.2 0.19"/>
    </body>
    <body name="shelf_right" childclass="obstacle" pos="0.6 -0.6 0">
      <geom name="shelf_right_low" type="box" pos="0 0 0.39" size="0.2 0.22 0.01"/>
      <geom name="shelf_right_high" type="box" pos="0 0 0.72" size="0.2 0.22 0.01"/>
      <geom name="shelf_right_back" type="box" pos="0.21 0 0.45" size="0.01 0.22 0.45"/>
      <geom name="shelf_right_leg" type="box" pos="0.1 0 0.19" size="0.1 0.2 0.19"/>
    </body>
  </worldbody>
</mujoco>
