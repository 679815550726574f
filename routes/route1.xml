<?xml version="1.0" encoding="utf-8"?>
<!-- Route-1 of Bakirci (2023): a 60 m straight at 90 deg; the robot starts centred on the line
     under its sensor array but turned 35 deg to the left (heading 125 deg). -->
<scenario name="route1" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md). The robot gives only its start: its properties are the
       calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="60"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="35" pivot="sensors"/>
  </robot>
</scenario>
