"""silcsim.report"""
