"""The robot: interfaces, kinematics, servo calibration, SSC-32 driver, camera."""
