"""Colour segmentation (HSV ranges, masks, connected regions), shared by the run's vision and
the calibration wizard; imports only numpy and OpenCV."""
