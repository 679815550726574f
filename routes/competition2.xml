<?xml version="1.0" encoding="utf-8"?>
<!-- Competition track 2: gaps. An oval of two 15 m straights and two half circles of radius 4 m:
     the first straight has a single 1.2 m break 7 m in, the second a dashed stretch (five 0.4 m
     gaps every 0.9 m from 5 m in), the second half circle a 0.5 m break at its middle. The
     longest gap allowed is 1.6 m (RoboCup Junior's 20 cm x 8). -->
<scenario name="competition2" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md, "Crossings and gaps"). The robot gives only its start:
       its properties are the calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="15">
      <gap at_m="7" length_m="1.2"/>
    </straight>
    <arc radius_m="4" angle_deg="180" direction="left"/>
    <straight length_m="15">
      <gap at_m="5" length_m="0.4" count="5" period_m="0.9"/>
    </straight>
    <arc radius_m="4" angle_deg="180" direction="left">
      <gap at_m="6.033" length_m="0.5"/>
    </arc>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="0" pivot="sensors"/>
  </robot>
</scenario>
