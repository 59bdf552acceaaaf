# swarmcomm with the CPU build of PyTorch; `platform` is the entrypoint, results go to /results.
#   docker build -t swarmcomm .
#   docker run --rm -v "$PWD/results:/results" swarmcomm sweep smoke
FROM python:3.11-slim

ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
ENV PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1 \
    MLFLOW_DISABLE_TELEMETRY=true \
    SWARMCOMM_RESULTS=/results \
    SWARMCOMM_EXPERIMENTS=/opt/swarmcomm/experiments

WORKDIR /opt/swarmcomm
# The CPU wheel first, so that the package's torch>=2.2 is already satisfied.
RUN pip install --index-url "$TORCH_INDEX_URL" "torch>=2.2"
COPY pyproject.toml README.md ./
COPY platform ./platform
COPY experiments ./experiments
COPY dashboards ./dashboards
RUN pip install -e ".[cluster]"

VOLUME /results
WORKDIR /results
ENTRYPOINT ["platform"]
CMD ["list"]
