<!-- The handover problem: as scene.xml, plus a post the mobile robot must drive around while it
     and the arm hold the object together. -->
<mujoco model="handover">
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <include file="../arm6/arm6.xml"/>
  <include file="mobile.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="2 -2 3" dir="-1 1 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1" contype="1" conaffinity="2"/>
    <geom name="post" type="box" pos="1.1 0 0.3" size="0.1 0.1 0.3" rgba="0.5 0.5 0.55 1" contype="1" conaffinity="2"/>
  </worldbody>
</mujoco>
