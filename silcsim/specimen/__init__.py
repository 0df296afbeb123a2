"""silcsim.specimen"""
