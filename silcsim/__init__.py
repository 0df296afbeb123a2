"""silcsim: virtual Short Impact Load Cell tests with an ESyS-Particle-compatible
bonded-particle DEM engine."""

__version__ = "0.1.0"
