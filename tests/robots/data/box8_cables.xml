<?xml version="1.0" encoding="utf-8"?>
<!-- Cables of box8 (written for paradapt tests); a second set with a pulley to test refusal -->
<cables default_cable_set="crossed">
  <cable_set id="crossed">
    <cable_ideal name="cable 1" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.2 -1.1 0.30000000000000004</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.15 -0.12 -0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.2 -1.1 2.7</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.15 -0.12 0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.2 1.1 0.30000000000000004</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.15 0.12 0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-1.2 1.1 2.7</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.15 0.12 -0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 5" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.2 -1.1 0.30000000000000004</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.15 -0.12 0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 6" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.2 -1.1 2.7</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.15 -0.12 -0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 7" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.2 1.1 0.30000000000000004</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.15 0.12 -0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 8" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>1.2 1.1 2.7</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.15 0.12 0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
  <cable_set id="with_pulley">
    <cable_ideal name="cable 1" attachment_reference="joint">
      <properties>
        <force_min>5</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <base_rotating_pulley>
          <fixed_location>1 1 3</fixed_location>
          <pulley_radius>0.04</pulley_radius>
        </base_rotating_pulley>
        <attachment>
          <link>1</link>
          <location>0.1 0.1 0.1</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
</cables>
