<mujoco model="mm_wheeled_n3">
  <compiler angle="radian"/>
  <option timestep="0.002" impratio="10" integrator="implicitfast" cone="elliptic"/>
  <statistic extent="50" center="25 25 0"/>
  <visual>
    <global offwidth="1920" offheight="1080"/>
    <quality offsamples="0"/>
    <headlight ambient="0.40000000000000002 0.40000000000000002 0.40000000000000002" diffuse="0.5 0.5 0.5"/>
    <map znear="0.01" zfar="50"/>
  </visual>
  <default>
    <default class="/"/>
  </default>
  <asset>
    <texture name="sky" class="/" type="skybox" builtin="gradient" rgb1="0.59999999999999998 0.75 0.90000000000000002" rgb2="0.10000000000000001 0.14999999999999999 0.25" width="256" height="256"/>
    <texture name="grid" class="/" type="2d" builtin="checker" rgb1="0.84999999999999998 0.84999999999999998 0.81999999999999995" rgb2="0.75 0.75 0.71999999999999997" mark="edge" markrgb="0.59999999999999998 0.59999999999999998 0.59999999999999998" width="256" height="256"/>
    <material name="ground" class="/" texture="grid" texrepeat="0.5 0.5" texuniform="true"/>
    <material name="chassis" class="/" rgba="0.20000000000000001 0.40000000000000002 0.80000000000000004 1"/>
    <material name="link" class="/" rgba="0.94999999999999996 0.55000000000000004 0.10000000000000001 1"/>
    <material name="hub" class="/" rgba="0.29999999999999999 0.29999999999999999 0.29999999999999999 1"/>
    <material name="tyre" class="/" rgba="0.10000000000000001 0.10000000000000001 0.10000000000000001 1"/>
    <material name="ellipse" class="/" rgba="0.69999999999999996 0.29999999999999999 0.29999999999999999 1"/>
    <material name="rod" class="/" rgba="0.34999999999999998 0.34999999999999998 0.45000000000000001 1"/>
    <material name="wall" class="/" rgba="0.59999999999999998 0.59999999999999998 0.55000000000000004 1"/>
    <material name="target" class="/" rgba="0.10000000000000001 0.80000000000000004 0.20000000000000001 0.59999999999999998"/>
    <material name="disc" class="/" rgba="0.20000000000000001 0.69999999999999996 1 0.25"/>
    <material name="ee" class="/" rgba="1 0.10000000000000001 0.10000000000000001 1"/>
  </asset>
  <worldbody>
    <light name="sun" class="/" directional="true" castshadow="false" pos="25 25 60" dir="0.20000000000000001 0.29999999999999999 -1" diffuse="0.59999999999999998 0.59999999999999998 0.59999999999999998"/>
    <geom name="ground" class="/" type="plane" contype="1" conaffinity="0" size="27.300000000000001 27.300000000000001 0.10000000000000001" material="ground" friction="1 0.0050000000000000001 0.0001" solref="0.0040000000000000001 1" pos="25 25 0"/>
    <geom name="target" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.5 0.0050000000000000001" material="target" pos="49 45 0.0050000000000000001"/>
    <camera name="overview" class="/" fovy="45" pos="25 -17.5 52.5" xyaxes="1 -0 0 0 0.79543172003249873 0.60604321526285621" mode="fixed"/>
    <body name="environment">
      <geom name="wall_left" class="/" type="box" contype="2" conaffinity="0" size="0.14999999999999999 25.300000000000001 0.65000000000000002" material="wall" pos="-0.14999999999999999 25 0.65000000000000002"/>
      <geom name="wall_lower" class="/" type="box" contype="2" conaffinity="0" size="25.300000000000001 0.14999999999999999 0.65000000000000002" material="wall" pos="25 -0.14999999999999999 0.65000000000000002"/>
      <geom name="wall_right" class="/" type="box" contype="2" conaffinity="0" size="0.14999999999999999 25.300000000000001 0.65000000000000002" material="wall" pos="50.149999999999999 25 0.65000000000000002"/>
      <geom name="wall_upper" class="/" type="box" contype="2" conaffinity="0" size="25.300000000000001 0.14999999999999999 0.65000000000000002" material="wall" pos="25 50.149999999999999 0.65000000000000002"/>
    </body>
    <body name="chassis" pos="0 0 0.29999999999999999">
      <freejoint name="chassis_free"/>
      <geom name="chassis_box" class="/" type="box" contype="0" conaffinity="2" size="0.90000000000000002 0.40000000000000002 0.28999999999999998" material="chassis" mass="40" pos="0 0 0.14000000000000001"/>
      <site name="rear_axle" class="/" pos="-0.90000000000000002 0 0" size="0.050000000000000003" rgba="1 1 0 1"/>
      <site name="arm_base" class="/" pos="0.90000000000000002 0 0.5" size="0.050000000000000003" rgba="1 1 0 1"/>
      <geom name="disc0" class="/" type="cylinder" contype="0" conaffinity="0" group="4" size="1.1180339887498949 0.0040000000000000001" material="disc" mass="0" pos="0 0 0.44"/>
      <camera name="track" class="/" fovy="45" pos="0 0 14" xyaxes="1 0 0 0 1 0" mode="track"/>
      <camera name="chase" class="/" fovy="50" pos="-8 0 5" xyaxes="0 -1 0 0.3786328457205041 0 0.92554695620567673" mode="fixed"/>
      <body name="link1" pos="0.90000000000000002 0 0.5">
        <joint name="joint1" class="/" type="hinge" axis="0 0 1" range="-1.5707963267948966 1.5707963267948966" armature="0.01"/>
        <geom name="link1" class="/" type="capsule" contype="0" conaffinity="2" size="0.050000000000000003" material="link" density="300" fromto="0.15000000000000002 0 0 0.65000000000000002 0 0"/>
        <geom name="hub1" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.069999999999999993 0.059999999999999998" material="hub" mass="0"/>
        <geom name="disc1" class="/" type="cylinder" contype="0" conaffinity="0" group="4" size="0.40000000000000002 0.0040000000000000001" material="disc" mass="0" pos="0.40000000000000002 0 -0.060000000000000005"/>
        <body name="link2" pos="0.80000000000000004 0 0">
          <joint name="joint2" class="/" type="hinge" axis="0 0 1" range="-3.1415926535897931 3.1415926535897931" armature="0.01"/>
          <geom name="link2" class="/" type="capsule" contype="0" conaffinity="2" size="0.050000000000000003" material="link" density="300" fromto="0.15000000000000002 0 0 0.65000000000000002 0 0"/>
          <geom name="hub2" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.069999999999999993 0.059999999999999998" material="hub" mass="0"/>
          <geom name="disc2" class="/" type="cylinder" contype="0" conaffinity="0" group="4" size="0.40000000000000002 0.0040000000000000001" material="disc" mass="0" pos="0.40000000000000002 0 -0.060000000000000005"/>
          <body name="link3" pos="0.80000000000000004 0 0">
            <joint name="joint3" class="/" type="hinge" axis="0 0 1" range="-3.1415926535897931 3.1415926535897931" armature="0.01"/>
            <geom name="link3" class="/" type="capsule" contype="0" conaffinity="2" size="0.050000000000000003" material="link" density="300" fromto="0.049999999999999989 0 0 0.75 0 0"/>
            <geom name="hub3" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.069999999999999993 0.059999999999999998" material="hub" mass="0"/>
            <geom name="disc3" class="/" type="cylinder" contype="0" conaffinity="0" group="4" size="0.60000000000000009 0.0040000000000000001" material="disc" mass="0" pos="0.40000000000000002 0 -0.060000000000000005"/>
            <site name="ee" class="/" group="1" pos="0.80000000000000004 0 0" material="ee" size="0.059999999999999998"/>
          </body>
        </body>
      </body>
      <body name="wheel_rear_left" pos="-0.90000000000000002 0.40000000000000002 0">
        <joint name="spin_rear_left" class="/" type="hinge" axis="0 1 0" armature="0.01"/>
        <geom name="wheel_rear_left" class="/" type="sphere" contype="0" conaffinity="1" condim="3" group="3" size="0.29999999999999999" friction="1 0.0050000000000000001 0.0001" mass="2" solref="0.0040000000000000001 1"/>
        <geom name="tyre_rear_left" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.29999999999999999" material="tyre" mass="0" fromto="0 -0.080000000000000002 0 0 0.080000000000000002 0"/>
      </body>
      <body name="wheel_rear_right" pos="-0.90000000000000002 -0.40000000000000002 0">
        <joint name="spin_rear_right" class="/" type="hinge" axis="0 1 0" armature="0.01"/>
        <geom name="wheel_rear_right" class="/" type="sphere" contype="0" conaffinity="1" condim="3" group="3" size="0.29999999999999999" friction="1 0.0050000000000000001 0.0001" mass="2" solref="0.0040000000000000001 1"/>
        <geom name="tyre_rear_right" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.29999999999999999" material="tyre" mass="0" fromto="0 -0.080000000000000002 0 0 0.080000000000000002 0"/>
      </body>
      <body name="knuckle_left" pos="0.90000000000000002 0.40000000000000002 0">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>
        <joint name="steer_left" class="/" type="hinge" axis="0 0 1" range="-1.4299863887650675 1.4299863887650675" armature="0.01"/>
        <body name="wheel_front_left" pos="0 0 0">
          <joint name="spin_front_left" class="/" type="hinge" axis="0 1 0" armature="0.01"/>
          <geom name="wheel_front_left" class="/" type="sphere" contype="0" conaffinity="1" condim="3" group="3" size="0.29999999999999999" friction="1 0.0050000000000000001 0.0001" mass="2" solref="0.0040000000000000001 1"/>
          <geom name="tyre_front_left" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.29999999999999999" material="tyre" mass="0" fromto="0 -0.080000000000000002 0 0 0.080000000000000002 0"/>
        </body>
      </body>
      <body name="knuckle_right" pos="0.90000000000000002 -0.40000000000000002 0">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.01 0.01 0.01"/>
        <joint name="steer_right" class="/" type="hinge" axis="0 0 1" range="-1.4299863887650675 1.4299863887650675" armature="0.01"/>
        <body name="wheel_front_right" pos="0 0 0">
          <joint name="spin_front_right" class="/" type="hinge" axis="0 1 0" armature="0.01"/>
          <geom name="wheel_front_right" class="/" type="sphere" contype="0" conaffinity="1" condim="3" group="3" size="0.29999999999999999" friction="1 0.0050000000000000001 0.0001" mass="2" solref="0.0040000000000000001 1"/>
          <geom name="tyre_front_right" class="/" type="cylinder" contype="0" conaffinity="0" group="1" size="0.29999999999999999" material="tyre" mass="0" fromto="0 -0.080000000000000002 0 0 0.080000000000000002 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="arm1" class="/" forcerange="-50000 50000" joint="joint1" kv="20000"/>
    <velocity name="arm2" class="/" forcerange="-50000 50000" joint="joint2" kv="20000"/>
    <velocity name="arm3" class="/" forcerange="-50000 50000" joint="joint3" kv="20000"/>
    <motor name="drive_left" class="/" ctrlrange="-200 200" joint="spin_rear_left"/>
    <motor name="drive_right" class="/" ctrlrange="-200 200" joint="spin_rear_right"/>
    <position name="steer_left" class="/" ctrlrange="-1.4299863887650675 1.4299863887650675" joint="steer_left" kp="400" kv="20"/>
    <position name="steer_right" class="/" ctrlrange="-1.4299863887650675 1.4299863887650675" joint="steer_right" kp="400" kv="20"/>
  </actuator>
  <sensor>
    <velocimeter name="rear_axle_vel" site="rear_axle"/>
    <frameangvel name="chassis_angvel" objtype="body" objname="chassis"/>
    <contact name="robot_contacts" body2="environment" subtree1="chassis" num="1" data="found" reduce="none"/>
  </sensor>
  <keyframe>
    <key name="initial" qpos="2.2344390159411942 4.5001244408904322 0.29999999999999999 1 0 0 0 1.0471975511965976 -0.78539816339744828 -0.78539816339744828 0 0 0.091579850142685673 0 0.088007373527740781 0" qvel="1 0.045000000000000005 0 0 0 0.050000000000000003 0.050000000000000003 0.050000000000000003 0.050000000000000003 3.2666666666666666 3.4000000000000004 0 3.2804132530995407 0 3.4132096331752027" ctrl="0.050000000000000003 0.050000000000000003 0.050000000000000003 0 0 0.091579850142685673 0.088007373527740781"/>
  </keyframe>
</mujoco>
