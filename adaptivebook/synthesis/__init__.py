"""The symbolic backstepping recursion of the paper (Section IV), derived once per plant and
compiled to graphs.
"""
