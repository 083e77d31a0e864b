"""The robot: its model from the URDF, its dynamics, the leg chain and the ZMP."""
