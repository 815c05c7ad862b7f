"""Live dashboard of the ball balancers (Panel + HoloViews).

It shows the figures of :mod:`autobalancer.views` (made from the solvers' results):

* :mod:`autobalancer.app.dashboard`: :func:`~autobalancer.app.dashboard.create_app`, the page;
* :mod:`autobalancer.app.server`: :func:`~autobalancer.app.server.serve`, the blocking server,
  run by ``autobalancer serve`` (a command this package plugs into the command line).

This module imports nothing, so ``import autobalancer.app`` stays cheap.
"""
