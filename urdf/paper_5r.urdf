<?xml version='1.0' encoding='utf-8'?>
<robot name="paper_5r">
  <link name="base"/>
  <link name="chain1_link1"/>
  <link name="chain1_link2"/>
  <link name="chain1_P"/>
  <link name="chain2_link1"/>
  <link name="chain2_link2"/>
  <link name="chain2_P"/>
  <joint name="chain1_active" type="revolute">
    <parent link="base"/>
    <child link="chain1_link1"/>
    <origin xyz="0.08 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain1_passive" type="revolute">
    <parent link="chain1_link1"/>
    <child link="chain1_link2"/>
    <origin xyz="0.12 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain1_P_joint" type="fixed">
    <parent link="chain1_link2"/>
    <child link="chain1_P"/>
    <origin xyz="0.1 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="chain2_active" type="revolute">
    <parent link="base"/>
    <child link="chain2_link1"/>
    <origin xyz="-0.08 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain2_passive" type="revolute">
    <parent link="chain2_link1"/>
    <child link="chain2_link2"/>
    <origin xyz="0.12 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain2_pin_P" type="revolute">
    <parent link="chain2_link2"/>
    <child link="chain2_P"/>
    <origin xyz="0.1 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
</robot>
