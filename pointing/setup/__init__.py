"""From files to plain objects: the config schema and its defaults, the calibration overlay,
and the builders of the learner, the vision and the camera model."""
