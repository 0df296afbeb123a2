"""silcsim.engine"""
