<?xml version="1.0" encoding="utf-8"?>
<!-- Route-2 of Bakirci (2023): a gently winding road ("completes the route by making periodic
     slight ... manoeuvres"): 10 m at 90 deg, four arcs of radius 50 m and 15 deg alternating
     right/left, 10 m (72.36 m, curvature 1/50 m). The paper's text does not fix the shape; the
     calibration (linefollow calibrate) fits this one far better than a right-hand curve of the
     same length and curvature (routes/route2_gentle.xml): objective 1.48 vs 2.96. The robot
     starts aligned. -->
<scenario name="route2" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md). The robot gives only its start: its properties are the
       calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="10"/>
    <arc radius_m="50" angle_deg="15" direction="right"/>
    <arc radius_m="50" angle_deg="15" direction="left"/>
    <arc radius_m="50" angle_deg="15" direction="right"/>
    <arc radius_m="50" angle_deg="15" direction="left"/>
    <straight length_m="10"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
  </robot>
</scenario>
