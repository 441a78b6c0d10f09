<?xml version="1.0" encoding="utf-8"?>
<!-- A spatial 8-cable robot written for paradapt tests in CASPR SCDM layout -->
<bodies_system>
  <links display_range="-2 2 -2 2 0 3" view_angle="-37 32">
    <link_rigid num="1" name="Box platform">
      <joint type="SPATIAL_EULER_XYZ" q_initial="0.05 -0.05 1.5 0.1 -0.05 0.15"/>
      <physical>
        <mass>3</mass>
        <com_location>0.0 0.0 -0.02</com_location>
        <end_location>0 0 0</end_location>
        <inertia ref="com">
          <Ixx>0.05</Ixx>
          <Iyy>0.06</Iyy>
          <Izz>0.04</Izz>
          <Ixy>0.0</Ixy>
          <Ixz>0.0</Ixz>
          <Iyz>0.0</Iyz>
        </inertia>
      </physical>
      <parent>
        <num>0</num>
        <location>0 0 0</location>
      </parent>
    </link_rigid>
  </links>
</bodies_system>
