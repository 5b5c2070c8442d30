"""Truth simulators: orbits, relative motion, attitude, target geometry, cameras, measurements, images."""
