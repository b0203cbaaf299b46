# The .py files here are the jupytext text form of the notebooks: pytest runs the .ipynb
# (through nbval), never the .py (doctest collection would execute them a second time).
collect_ignore_glob = ["*.py"]
