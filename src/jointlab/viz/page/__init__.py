"""The interactive parts of the report page (``jointlab report``): the runs' time series read
from their CSVs (:mod:`.series`), the drive data a run is checked against (:mod:`.drives`), the
comparison table (:mod:`.compare`), the findings table (:mod:`.findings`) and the page's own
script and the bundled plotting library (:mod:`.assets`).

Everything the page loads lies in ``DIR/_page/`` beside ``DIR/index.html``: plotly.js's basic
bundle ``plotly-basic.min.js`` (scatter, bar, pie), vendored in ``vendor/`` with its licence and
origin, the page's script, and one data file per experiment. Nothing is fetched from the network when the page is viewed.
"""
