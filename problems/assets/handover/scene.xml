<!-- Handover: the fixed 6-DOF arm of arm6 (q[0:6]) and the mobile robot (q[6:8]) in an open room.
     Scene of the Handover dataset. -->
<mujoco model="handover_scene">
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <include file="../arm6/arm6.xml"/>
  <include file="mobile.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="2 -2 3" dir="-1 1 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1" contype="1" conaffinity="2"/>
  </worldbody>
</mujoco>
