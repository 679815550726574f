<?xml version="1.0" encoding="utf-8"?>
<!-- Two robots on one route (format 2, docs/scenario_schema.md). "lead" is the calibrated
     default robot and starts 3 m ahead; "slow" cruises at a lower duty with a wider steering
     table, so it is a different robot and gets a simulator of its own. A post stands beside the
     line and a crate beside the arc; collisions between robots and with objects end an episode. -->
<scenario name="two_robots" format_version="2">
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="12"/>
    <arc radius_m="6" angle_deg="90" direction="right"/>
    <straight length_m="8"/>
    <corner angle_deg="60" direction="left"/>
    <straight length_m="10"/>
  </route>
  <robot name="lead">
    <start progress_m="3"/>
  </robot>
  <robot name="slow">
    <manoeuvres cruise_duty="0.45" deltas_3_duty="0.08 0.18 0.32" deltas_5_duty="0.04 0.1 0.18 0.28 0.4"/>
    <start progress_m="0" lateral_offset_m="0.05" heading_offset_deg="10" pivot="sensors"/>
  </robot>
  <objects>
    <circle name="post" x_m="1.5" y_m="6" radius_m="0.2"/>
    <rectangle name="crate" x_m="8" y_m="13" length_m="1" width_m="0.6" heading_deg="30"/>
  </objects>
  <collisions robots="true" objects="true"/>
</scenario>
