<?xml version="1.0" encoding="utf-8"?>
<!-- spatial_manipulators/Cubic_Spatial/Cubic_Spatial: numbers transcribed from github darwinlau/CASPR, data/model_config/models/SCDM/spatial_manipulators/Cubic_Spatial/Cubic_Spatial_cables.xml, for paradapt tests -->
<cables default_cable_set="result_collection_CS">
  <cable_set id="result_collection_CS">
    <cable_ideal name="cable 1" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>0 0 0</location></attachment>
        <attachment><link>1</link><location>-0.06 -0.03 -0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>0 0 1</location></attachment>
        <attachment><link>1</link><location>-0.06 -0.03 0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>0 1 0</location></attachment>
        <attachment><link>1</link><location>-0.06 0.03 -0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>0 1 1</location></attachment>
        <attachment><link>1</link><location>-0.06 0.03 0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 5" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>1 0 0</location></attachment>
        <attachment><link>1</link><location>0.06 -0.03 -0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 6" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>1 0 1</location></attachment>
        <attachment><link>1</link><location>0.06 -0.03 0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 7" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>1 1 0</location></attachment>
        <attachment><link>1</link><location>0.06 0.03 -0.015</location></attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 8" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>80</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>1 1 1</location></attachment>
        <attachment><link>1</link><location>0.06 0.03 0.015</location></attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
</cables>
