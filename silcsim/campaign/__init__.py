"""silcsim.campaign"""
