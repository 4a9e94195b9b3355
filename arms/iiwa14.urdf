<?xml version="1.0"?>
<!-- KUKA LBR iiwa 14 R820 for Drake (tests/drake/iiwa_peer.py): the kinematics
     of arms/iiwa14.toml (standard DH: joint i turns about z of frame i-1, then
     Tz(d) Tx(a) Rx(alpha)), its joint limits and speed limits. Frames follow
     the DH chain, not KUKA's own URDF; masses and inertias are round
     placeholders (the peer runs without gravity under PD position control).
     The tool frame is the flange (d7). -->
<robot name="iiwa14">
  <link name="base"><inertial><mass value="5"/><inertia ixx="0.05" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="link1"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839036" upper="2.96705972839036" velocity="1.48352986419518" effort="1000"/>
  </joint>
  <transmission name="t1"><type>transmission_interface/SimpleTransmission</type><joint name="joint1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a1"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="link2"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.36" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023932" upper="2.0943951023932" velocity="1.48352986419518" effort="1000"/>
  </joint>
  <transmission name="t2"><type>transmission_interface/SimpleTransmission</type><joint name="joint2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a2"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="link3"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839036" upper="2.96705972839036" velocity="1.74532925199433" effort="1000"/>
  </joint>
  <transmission name="t3"><type>transmission_interface/SimpleTransmission</type><joint name="joint3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a3"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="link4"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.42" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023932" upper="2.0943951023932" velocity="1.30899693899575" effort="1000"/>
  </joint>
  <transmission name="t4"><type>transmission_interface/SimpleTransmission</type><joint name="joint4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a4"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="link5"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96705972839036" upper="2.96705972839036" velocity="2.26892802759263" effort="1000"/>
  </joint>
  <transmission name="t5"><type>transmission_interface/SimpleTransmission</type><joint name="joint5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a5"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="link6"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.4" rpy="-1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023932" upper="2.0943951023932" velocity="2.35619449019234" effort="1000"/>
  </joint>
  <transmission name="t6"><type>transmission_interface/SimpleTransmission</type><joint name="joint6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a6"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="link7"><inertial><mass value="4"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05432619099008" upper="3.05432619099008" velocity="2.35619449019234" effort="1000"/>
  </joint>
  <transmission name="t7"><type>transmission_interface/SimpleTransmission</type><joint name="joint7"><hardwareInterface>EffortJointInterface</hardwareInterface></joint><actuator name="a7"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
  <link name="tool"/>
  <joint name="tool_joint" type="fixed"><parent link="link7"/><child link="tool"/><origin xyz="0 0 0.126" rpy="0 0 0"/></joint>
</robot>
