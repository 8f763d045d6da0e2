"""groundstation: fly a Crazyflie 2.1 to a vertical wall and make it perch."""

__version__ = "0.1.0"
