<?xml version="1.0" encoding="utf-8"?>
<!-- A showcase of format 2's optional parts (docs/scenario_schema.md): a textured ground (noise
     and patches, which the sensors read), a polyline piece, a robot with its
     own sensor array and motor, placed by an absolute pose, and obstacles without collisions. -->
<scenario name="textured_ground" format_version="2">
  <simulation time_step_s="0.02"/>
  <ground brightness="0.2">
    <noise amplitude="0.05" cell_m="0.5" seed="7"/>
    <rectangle x_m="5" y_m="10" length_m="4" width_m="2" heading_deg="15" brightness="0.35"/>
    <circle x_m="-3" y_m="20" radius_m="1.5" brightness="0.05"/>
  </ground>
  <route line_width_m="0.15" line_brightness="0.9">
    <start x_m="0" y_m="0" heading_deg="90"/>
    <straight length_m="8"/>
    <arc radius_m="4" angle_deg="45" direction="left"/>
    <polyline>
      <point x_m="-6" y_m="16"/>
      <point x_m="-6" y_m="26"/>
      <point x_m="0" y_m="30"/>
    </polyline>
    <straight length_m="5"/>
  </route>
  <robot name="scout" track_width_m="0.35" wheel_radius_m="0.05">
    <motor gain_rad_s_per_duty="20" tau_m_s="0.1" tau_d_s="0.03" tau_e_s="0.01"/>
    <sensors count="8" pitch_m="0.09" offset_m="0.22" threshold="0.55" noise_std="0" polarity="bright"/>
    <footprint length_m="0.4" width_m="0.7" rear_m="0.08"/>
    <start x_m="0.1" y_m="1" heading_deg="95"/>
  </robot>
  <objects>
    <circle name="cone" x_m="2" y_m="4" radius_m="0.25"/>
  </objects>
</scenario>
