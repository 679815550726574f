<?xml version="1.0" encoding="utf-8"?>
<!-- Competition track 4: tight arcs, down to radius 0.8 m (Robotrace's 10 cm minimum x 8; 5.3
     line widths): an S-bend of radius 1 m, a hairpin of radius 0.8 m (its legs 1.6 m apart), a quarter
     circle of radius 1.2 m, straights between. -->
<scenario name="competition4" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md, "Crossings and gaps"). The robot gives only its start:
       its properties are the calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="8"/>
    <arc radius_m="1" angle_deg="90" direction="right"/>
    <arc radius_m="1" angle_deg="90" direction="left"/>
    <straight length_m="4"/>
    <arc radius_m="0.8" angle_deg="180" direction="right"/>
    <straight length_m="6"/>
    <arc radius_m="1.2" angle_deg="90" direction="left"/>
    <straight length_m="8"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
  </robot>
</scenario>
