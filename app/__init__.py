"""Live dashboard of the ball balancers (Panel + HoloViews).

It shows the figures of :mod:`autobalancer.views` (made from the solvers' results):

* :mod:`autobalancer.app.page`: :func:`~autobalancer.app.page.create_app`, the page, with a
  section per paper (:mod:`~autobalancer.app.friction_section`,
  :mod:`~autobalancer.app.shaft_section`, both extending :mod:`~autobalancer.app.section`);
* :mod:`autobalancer.app.server`: :func:`~autobalancer.app.server.serve`, the blocking server,
  run by ``autobalancer serve`` (a command this package plugs into the command line).

This module imports nothing, so ``import autobalancer.app`` stays cheap.
"""
