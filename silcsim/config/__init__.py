"""silcsim.config"""
