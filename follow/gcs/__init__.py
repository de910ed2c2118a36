"""The ground station's side: the MAVLink camera component for QGroundControl's
click-to-track."""
