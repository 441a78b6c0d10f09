<?xml version="1.0" encoding="utf-8"?>
<!-- spatial_manipulators/Cubic_Spatial/Cubic_Spatial: numbers transcribed from github darwinlau/CASPR, data/model_config/models/SCDM/spatial_manipulators/Cubic_Spatial/Cubic_Spatial_bodies.xml, for paradapt tests -->
<bodies_system>
  <links>
    <link_rigid num="1" name="platform">
      <joint type="SPATIAL_EULER_XYZ" q_initial="0.38 0.44 0.47 0 0 0" q_min="0.0 0.0 0.0 -3.1416 -3.1416 -3.1416" q_max="0.76 0.88 0.94 3.1416 3.1416 3.1416"/>
      <physical>
        <mass>1</mass>
        <com_location>0.0 0.0 0.0</com_location>
        <end_location>0 0 0</end_location>
        <inertia ref="com">
          <Ixx>0.000375</Ixx>
          <Iyy>0.001275</Iyy>
          <Izz>0.0015</Izz>
          <Ixy>0.0</Ixy>
          <Ixz>0.0</Ixz>
          <Iyz>0.0</Iyz>
        </inertia>
      </physical>
      <parent>
        <num>0</num>
        <location>0.12 0.06 0.03</location>
      </parent>
    </link_rigid>
  </links>
</bodies_system>
