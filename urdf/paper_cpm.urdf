<?xml version='1.0' encoding='utf-8'?>
<robot name="paper_cpm">
  <link name="base"/>
  <link name="chain1_carriage"/>
  <link name="chain1_link1"/>
  <link name="chain1_link2"/>
  <link name="chain1_link3"/>
  <link name="chain1_P"/>
  <link name="chain2_carriage"/>
  <link name="chain2_link1"/>
  <link name="chain2_link2"/>
  <link name="chain2_link3"/>
  <link name="chain2_P"/>
  <link name="chain3_carriage"/>
  <link name="chain3_link1"/>
  <link name="chain3_link2"/>
  <link name="chain3_link3"/>
  <link name="chain3_P"/>
  <link name="platform"/>
  <link name="platform_1"/>
  <link name="platform_2"/>
  <joint name="chain1_slider" type="prismatic">
    <parent link="base"/>
    <child link="chain1_carriage"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="1.0 0.0 0.0"/>
    <limit effort="100.0" velocity="1.0" lower="-0.5" upper="0.5"/>
  </joint>
  <joint name="chain1_r1" type="revolute">
    <parent link="chain1_carriage"/>
    <child link="chain1_link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain1_r2" type="revolute">
    <parent link="chain1_link1"/>
    <child link="chain1_link2"/>
    <origin xyz="0.075 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain1_r3" type="revolute">
    <parent link="chain1_link2"/>
    <child link="chain1_link3"/>
    <origin xyz="0.075 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain1_P_joint" type="fixed">
    <parent link="chain1_link3"/>
    <child link="chain1_P"/>
    <origin xyz="0.018 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="chain2_slider" type="prismatic">
    <parent link="base"/>
    <child link="chain2_carriage"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="100.0" velocity="1.0" lower="-0.5" upper="0.5"/>
  </joint>
  <joint name="chain2_r1" type="revolute">
    <parent link="chain2_carriage"/>
    <child link="chain2_link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain2_r2" type="revolute">
    <parent link="chain2_link1"/>
    <child link="chain2_link2"/>
    <origin xyz="0.075 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain2_r3" type="revolute">
    <parent link="chain2_link2"/>
    <child link="chain2_link3"/>
    <origin xyz="0.075 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain2_P_joint" type="fixed">
    <parent link="chain2_link3"/>
    <child link="chain2_P"/>
    <origin xyz="0.018 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="chain3_slider" type="prismatic">
    <parent link="base"/>
    <child link="chain3_carriage"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-0.5" upper="0.5"/>
  </joint>
  <joint name="chain3_r1" type="revolute">
    <parent link="chain3_carriage"/>
    <child link="chain3_link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain3_r2" type="revolute">
    <parent link="chain3_link1"/>
    <child link="chain3_link2"/>
    <origin xyz="0.075 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain3_r3" type="revolute">
    <parent link="chain3_link2"/>
    <child link="chain3_link3"/>
    <origin xyz="0.075 0.0 0.0" rpy="0.0 -0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="100.0" velocity="1.0" lower="-6.283185307179586" upper="6.283185307179586"/>
  </joint>
  <joint name="chain3_P_joint" type="fixed">
    <parent link="chain3_link3"/>
    <child link="chain3_P"/>
    <origin xyz="0.018 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="platform_joint" type="fixed">
    <parent link="chain3_P"/>
    <child link="platform"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0"/>
  </joint>
  <joint name="platform_1_joint" type="fixed">
    <parent link="chain3_P"/>
    <child link="platform_1"/>
    <origin xyz="0.0 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
  </joint>
  <joint name="platform_2_joint" type="fixed">
    <parent link="chain3_P"/>
    <child link="platform_2"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 -0.0 0.0"/>
  </joint>
</robot>
