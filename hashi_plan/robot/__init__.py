"""The HASHI robot description: geometry, servos, URDF and the loaded models."""
