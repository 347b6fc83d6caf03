"""The bottom floor: the CasADi graph engine, errors, input validation, params plumbing, the
result types, the safe expression parser and atomic output folders. Nothing here knows a
paper's law.
"""
