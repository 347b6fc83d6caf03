"""The bottom floor: the CasADi graph engine, errors, input validation, params plumbing, the
safe expression parser and atomic output folders. Nothing here knows a paper's law.
"""
