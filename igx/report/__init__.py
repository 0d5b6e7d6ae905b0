"""Registry -> tidy DataFrame -> aggregates with bootstrap intervals -> Figure 2, tables, claims.

Imports `igx.runs` and `environments`, never `igx.agents`: nothing here needs torch.
"""
