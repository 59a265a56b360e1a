<?xml version="1.0" encoding="utf-8"?>
<bodies_system>
  <links>
    <link_rigid num="1" name="arm">
      <joint type="R_Y" q_initial="0"/>
      <physical>
        <mass>1</mass>
        <com_location>0 0 0.5</com_location>
        <end_location>0 0 1</end_location>
        <inertia ref="com"><Ixx>0.08</Ixx><Iyy>0.08</Iyy><Izz>0.0</Izz><Ixy>0</Ixy><Ixz>0</Ixz><Iyz>0</Iyz></inertia>
      </physical>
      <parent><num>0</num><location>0 0 0</location></parent>
    </link_rigid>
  
</bodies_system>
