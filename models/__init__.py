"""Data files of acm-design (installed as the package ``acm_design.models``).

Every parameter of the arm, the reference trajectory and the experiments lives in
the TOML files beside this file; code derives every variant from them.
"""
