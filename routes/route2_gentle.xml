<?xml version="1.0" encoding="utf-8"?>
<!-- The other candidate shape of Route-2 of Bakirci (2023): a gentle right-hand curve ("periodic
     slight rightward manoeuvres"): 10 m at 90 deg, an arc of radius 50 m turning right through
     60 deg, 10 m. The robot starts aligned. The calibration prefers the winding road of the same
     length and curvature (routes/route2.xml): see the README. -->
<scenario name="route2_gentle" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md). The robot gives only its start: its properties are the
       calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="10"/>
    <arc radius_m="50" angle_deg="60" direction="right"/>
    <straight length_m="10"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
  </robot>
</scenario>
