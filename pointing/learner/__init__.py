"""The developmental learner of the paper: the MRAN sensorimotor map, habituation and
saturation, the LCAS schedule and the Q-learning attempt module; pure computation, no devices."""
