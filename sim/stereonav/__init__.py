"""stereonav: onboard motion determination of an uncooperative target from stereo images.

Sub-packages:
  stereonav.flight  the C++ flight software, bound with pybind11 (compiled extension)
  stereonav.sim     truth simulators and measurement injection (pure Python)
"""

__version__ = "0.1.0"
