"""silcsim.analysis"""
