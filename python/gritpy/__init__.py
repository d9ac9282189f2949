"""gritpy: analysis of grit simulations of the granular Rayleigh-Taylor instability.

Modules
-------
io        readers of grit snapshots, grid fields, series, pictures (GritFormatError)
render    camera-like pictures, layer colours, time panels, animations
civ       correlation image velocimetry (thesis eqs 3.1-3.7) and its check against a simulation
stats     velocity histograms, power spectra / wave numbers, 2-D autocorrelation (eq 6.1)
mixing    excess path length (eq 6.2), pair separation, power-law fits
figures   figures like thesis figs 6.1, 6.4, 6.5
synthetic synthetic grit-format data for tests and demonstrations

Command line: ``python3 -m gritpy --help``, or ``gritpy --help`` once pip-installed
(``pip install -e python``, see python/pyproject.toml).
"""

__version__ = "0.1.0"

from .io import GritFormatError  # noqa: E402,F401
