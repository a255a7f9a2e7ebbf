<robot name="tricky">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.05 -0.02 0.1" rpy="0.3 -0.2 0.7"/><mass value="2.1"/>
    <inertia ixx="0.02" ixy="0.003" ixz="-0.001" iyy="0.03" iyz="0.002" izz="0.015"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.2 0.01 0" rpy="0 0 0"/><mass value="1.3"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.7"/>
    <inertia ixx="0.002" ixy="0.0001" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial></link>
  <link name="payload"><inertial><origin xyz="0.01 0 0.02" rpy="0 0 0"/><mass value="0.4"/>
    <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0003"/></inertial></link>
  <link name="cam"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 0 0.3" rpy="0.1 0.2 -0.3"/><axis xyz="0.3 -0.5 0.81"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.1 0.2" rpy="1.5707963267948966 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.4 0 0" rpy="0 -0.4 0"/><axis xyz="0 0 -1"/></joint>
  <joint name="fix_payload" type="fixed"><parent link="l3"/><child link="payload"/>
    <origin xyz="0 0.05 0.1" rpy="0.2 0 0"/></joint>
  <joint name="fix_cam" type="fixed"><parent link="payload"/><child link="cam"/>
    <origin xyz="0.02 0 0.03" rpy="0 1.5707963267948966 -1.5707963267948966"/></joint>
</robot>
