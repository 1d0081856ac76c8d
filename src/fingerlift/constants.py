"""Physical constants and the package version, shared by every layer."""

GRAVITY = 9.81  # m/s^2, along -y
VERSION = "0.1.0"
