<?xml version="1.0" encoding="utf-8"?>
<!-- Competition track 1: a figure-eight of straights and arcs with one 90 deg crossing. From
     (0, 0) at 45 deg: 8 m straight (the crossing at its middle, 4 m in), a 270 deg arc left of
     radius 4 m, 8 m straight crossing the first at right angles, a 270 deg arc right of radius
     4 m back to the start (a tangential rejoin, as Route-4's). 53.7 m; each pass is straight for
     4 m before and after the crossing (the rule asks 0.8 m). -->
<scenario name="competition1" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md, "Crossings and gaps"). The robot gives only its start:
       its properties are the calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="45"/>
    <straight length_m="8"/>
    <arc radius_m="4" angle_deg="270" direction="left"/>
    <straight length_m="8"/>
    <arc radius_m="4" angle_deg="270" direction="right"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
  </robot>
</scenario>
