"""silcsim.calibration"""
