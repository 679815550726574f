{
  "observation_mode": "reading+speeds",
  "randomize": {
    "start_lateral_m": 0.05,
    "start_heading_rad": 0.1
  }
}
