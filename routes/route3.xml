<?xml version="1.0" encoding="utf-8"?>
<!-- Route-3 of Bakirci (2023): 20 m at 90 deg, a sharp right-angle turn right to 0 deg, 15 m,
     a sharp turn left to 90 deg, 75 m, a sharp turn left to 180 deg, 20 m. The robot starts
     centred under its array at heading 40 deg (50 deg to the right). -->
<scenario name="route3" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md). The robot gives only its start: its properties are the
       calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="20"/>
    <corner angle_deg="90" direction="right"/>
    <straight length_m="15"/>
    <corner angle_deg="90" direction="left"/>
    <straight length_m="75"/>
    <corner angle_deg="90" direction="left"/>
    <straight length_m="20"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="-50" pivot="sensors"/>
  </robot>
</scenario>
