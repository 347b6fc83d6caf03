"""Control laws as python-control IO systems: the shared base (:mod:`adaptivebook.laws.base`),
regulation (Theorems 1 and 2, Section III, remedies), tracking and MRAC.
"""
