"""Figures: each function reads result tables (pandas DataFrames) and returns a matplotlib
Figure; none recomputes physics. The commands save them with :func:`study.io.save_figure`."""
