"""Built on everything below: the paper's Section V, figures, parameter studies, exercises and
the command line.
"""
