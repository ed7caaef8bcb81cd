"""The interactive parts of the report page (``jointlab report``): the runs' time series read
from their CSVs (:mod:`.series`), the drive data a run is checked against (:mod:`.drives`), the
comparison table (:mod:`.compare`), the findings table (:mod:`.findings`) and the page's own
script and the bundled plotting library (:mod:`.assets`).

Everything the page loads lies in ``DIR/_page/`` beside ``DIR/index.html``: plotly's
``plotly.min.js`` copied from the ``plotly`` package, the page's script, and one data file per
experiment. Nothing is fetched from the network when the page is viewed.
"""
