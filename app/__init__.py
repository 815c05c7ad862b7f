"""Live dashboard of the dry-friction ball balancer (Panel + HoloViews).

* :mod:`autobalancer.app.figures`: pure functions from result objects to HoloViews elements,
  shared with headless exporters (no widgets);
* :mod:`autobalancer.app.dashboard`: :func:`~autobalancer.app.dashboard.create_app`, the page;
* :mod:`autobalancer.app.server`: :func:`~autobalancer.app.server.serve`, the blocking server,
  also run by ``python -m autobalancer.app``.

This module imports nothing, so ``import autobalancer.app`` stays cheap.
"""
