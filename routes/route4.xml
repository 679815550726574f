<?xml version="1.0" encoding="utf-8"?>
<!-- Route-4 of Bakirci (2023): 20 m at 90 deg, a full clockwise circle of radius 10 m (it meets
     the straight again where it began), 30 m. The robot starts centred under its array at
     heading 45 deg (45 deg to the right). -->
<scenario name="route4" format_version="2">
  <!-- Format 2 (docs/scenario_schema.md). The robot gives only its start: its properties are the
       calibrated defaults (linefollow_env/data/robot_default.json). -->
  <simulation time_step_s="0.02"/>
  <ground brightness="0.15"/>
  <route line_width_m="0.15" line_brightness="0.85">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="20"/>
    <arc radius_m="10" angle_deg="360" direction="right"/>
    <straight length_m="30"/>
  </route>
  <robot name="vclr">
    <start progress_m="0" lateral_offset_m="0" heading_offset_deg="-45" pivot="sensors"/>
  </robot>
</scenario>
