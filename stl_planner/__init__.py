"""STL mission planning on Catmull-Rom and rest-to-rest splines (thesis chapters 3-4)."""

__version__ = "0.1.0"
