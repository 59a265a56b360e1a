<?xml version="1.0" encoding="utf-8"?>
<cables default_cable_set="two">
  <cable_set id="two">
    <cable_passive_linear_spring name="left" attachment_reference="joint">
      <properties><K>5</K></properties>
      <attachments>
        <attachment><link>0</link><location>-0.5 0 0</location></attachment>
        <attachment><link>1</link><location>0 0 0.8</location></attachment>
      </attachments>
    </cable_passive_linear_spring>
    <cable_ideal name="right" attachment_reference="joint">
      <properties><force_min>0</force_min><force_max>100</force_max></properties>
      <attachments>
        <attachment><link>0</link><location>0.5 0 0</location></attachment>
        <attachment><link>1</link><location>0 0 0.8</location></attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
</cables>
