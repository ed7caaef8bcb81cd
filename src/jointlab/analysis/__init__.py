"""Stability analysis of a row: its linear sampled-data model, predicted and measured boundaries.

* :func:`linear_loop`: the discrete closed loop (python-control) of a controller on a plant at
  its rest point, with poles, spectral radius and margins (:mod:`jointlab.analysis.linear`);
* :func:`stability`: whether a run was stable, from its error and speed envelope
  (:mod:`jointlab.analysis.stability`);
* :func:`predict_boundary`, :func:`measure_boundary`: where one feature's value turns a row
  unstable, on the linear model and on MuJoCo (:mod:`jointlab.analysis.boundaries`);
* ``jointlab boundaries``: a boundaries file's rows (:mod:`jointlab.analysis.files`), their
  bisections advanced together in batches (:mod:`jointlab.analysis.study`), the outputs
  (:mod:`jointlab.analysis.output`) and the page rendered from them (:mod:`jointlab.analysis.report`).

See docs/boundaries.md.
"""

from jointlab.analysis.boundaries import FEATURES, Boundary, measure_boundary, predict_boundary, variant
from jointlab.analysis.linear import LinearLoop, Margins, RestPoint, linear_loop, rest_point
from jointlab.analysis.stability import Stability, stability, stability_of

__all__ = ["FEATURES", "Boundary", "LinearLoop", "Margins", "RestPoint", "Stability", "linear_loop",
           "measure_boundary", "predict_boundary", "rest_point", "stability", "stability_of", "variant"]
