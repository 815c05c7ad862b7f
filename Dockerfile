# The autobalancer dashboard (Panel/Bokeh server) as a container for teaching demos.
#
#   docker build -t autobalancer .
#   docker run -p 5006:5006 -e AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN=localhost:5006 autobalancer
#
# tests/test_docker.py lints this file and runs its ENV, COPY, `RUN pip install` and CMD
# steps in a clean virtual environment: keep each install and serve step a plain
# RUN/ENV/CMD instruction, the CMD and the HEALTHCHECK in JSON (exec) form, and every
# setting of the server an AUTOBALANCER_* variable (read by autobalancer.app.server).
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore

# An unprivileged user with a fixed numeric id (so `runAsNonRoot` checks can verify it).
RUN useradd --create-home --uid 10001 --user-group --shell /usr/sbin/nologin autobalancer

# A normal (non-editable) install of the package from the repository's own files.
WORKDIR /opt/autobalancer/src
COPY pyproject.toml README.md ./
COPY core/ core/
COPY app/ app/
COPY assets/ assets/
RUN pip install --no-cache-dir .

# The server's settings; override any of them with `docker run -e NAME=VALUE`.
#   AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN  host[:port] entries (comma-separated) that the page
#                                        is opened from, as in the browser's address bar
#   AUTOBALANCER_NUM_PROCS               server processes (0: one per CPU); two by default: a
#                                        class of 30 entering a value a second gets its maps
#                                        within 0.5 s (95 %) from two, only sometimes from
#                                        one (docs/dashboard.md, "Serving a class"); each
#                                        process holds ~0.4-0.5 GiB
#   AUTOBALANCER_NUM_THREADS             threads that process browser events
ENV AUTOBALANCER_ADDRESS=0.0.0.0 \
    AUTOBALANCER_PORT=5006 \
    AUTOBALANCER_ALLOW_WEBSOCKET_ORIGIN=localhost:5006,127.0.0.1:5006 \
    AUTOBALANCER_NUM_PROCS=2 \
    AUTOBALANCER_NUM_THREADS=4

USER 10001:10001
WORKDIR /home/autobalancer
EXPOSE 5006

# Compile the numba kernels once, into the user's cache (~/.cache/numba), so that the first
# time response and the first stick-slip run in a running container do not wait ~15 s and
# ~11 s for them.
RUN autobalancer simulate --t-end 0.002 && autobalancer friction-sim --runs 1 --t-max 0.01

# GET /liveness answers 200 while the server runs (curl is not in slim images).
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request as r; r.urlopen('http://127.0.0.1:' + os.environ.get('AUTOBALANCER_PORT', '5006') + '/liveness', timeout=4)"]

CMD ["autobalancer", "serve"]
