<!-- The 6-DOF arm beside a table. Scene of the Orient and Tilt datasets. -->
<mujoco model="arm6_scene">
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <include file="arm6.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="2 -2 3" dir="-1 1 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1" contype="1" conaffinity="2"/>
    <geom name="table" type="box" pos="0.8 0 0.19" size="0.3 0.5 0.19" rgba="0.6 0.45 0.3 1" contype="1" conaffinity="2"/>
  </worldbody>
</mujoco>
