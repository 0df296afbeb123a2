"""silcsim.experiments"""
