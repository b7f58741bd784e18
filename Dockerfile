# ShiftCal: REST API and dashboard.  Build: docker build -t shiftcal .   Run: docker run -p 8000:8000 -v shiftcal-data:/data shiftcal
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# the package (pyproject + sources), then the dashboard it serves
COPY pyproject.toml setup.py README.md ./
COPY backend ./backend
COPY calib_store ./calib_store
COPY frontend ./frontend

RUN pip install . \
    && useradd --create-home --uid 10001 --shell /usr/sbin/nologin shiftcal \
    && mkdir -p /data /app/numba-cache \
    && chown shiftcal:shiftcal /data /app/numba-cache

# compile the simulator kernel at build time into a cache the server user can read and extend
ENV NUMBA_CACHE_DIR=/app/numba-cache
RUN cd / && python -c "from backend.sim import simulate; simulate('hill-10deg')" \
    && chown -R shiftcal:shiftcal /app/numba-cache

ENV SHIFTCAL_DATABASE_URL=sqlite:////data/shiftcal.sqlite3 \
    SHIFTCAL_FRONTEND_DIR=/app/frontend
VOLUME ["/data"]

USER shiftcal
EXPOSE 8000

HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; r = urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4); sys.exit(0 if r.status == 200 else 1)"]

CMD ["shiftcal", "serve", "--host", "0.0.0.0", "--port", "8000"]
