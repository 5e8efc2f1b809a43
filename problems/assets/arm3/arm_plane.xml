<!-- The arm-plane problem: the 3-DOF arm keeps its end effector on the plane z = 0.3 and must get
     around a tall column standing in front of it. -->
<mujoco model="arm_plane">
  <compiler angle="radian"/>
  <option timestep="0.01"/>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <include file="arm3.xml"/>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.8 0.8 0.8"/>
    <light pos="2 -2 3" dir="-1 1 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.9 0.9 0.9 1" contype="1" conaffinity="2"/>
    <geom name="column" type="cylinder" pos="0.7 0 0.6" size="0.07 0.6" rgba="0.5 0.5 0.55 1" contype="1" conaffinity="2"/>
  </worldbody>
</mujoco>
