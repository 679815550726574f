<?xml version="1.0" encoding="utf-8"?>
<!-- Competition track 3: acute corners. 12 m at 90 deg, a sharp 120 deg turn right, 10 m, a
     sharp 135 deg turn left, 12 m, a 90 deg turn right, 8 m. The paper's controllers were built
     for corners up to 90 deg (Route-3): failing here is an honest result. -->
<scenario name="competition3" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md, "Crossings and gaps"). The robot gives only its start:
       its properties are the calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="12"/>
    <corner angle_deg="120" direction="right"/>
    <straight length_m="10"/>
    <corner angle_deg="135" direction="left"/>
    <straight length_m="12"/>
    <corner angle_deg="90" direction="right"/>
    <straight length_m="8"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
  </robot>
</scenario>
