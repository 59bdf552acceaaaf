# swarmcomm with the CPU build of PyTorch; `platform` is the entrypoint.
#   docker build -t swarmcomm .
#   docker run --rm --init -v "$PWD/results:/results" swarmcomm sweep smoke
# /results is the store (MLflow database, artifacts, exports, demos): mount a folder there.
# The working directory /opt/swarmcomm is laid out as a clone, so the documented paths work:
# results/policies (the shipped policies) and results/reference (the runs behind the report).
# bash container/check builds this image and runs the documented container commands.
ARG BASE_IMAGE=python:3.11-slim
FROM $BASE_IMAGE

ARG TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
# Behind a TLS-intercepting proxy: the path of its CA bundle inside the build (mounted there).
ARG PIP_CERT
ENV PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1 \
    MLFLOW_DISABLE_TELEMETRY=true \
    SWARMCOMM_RESULTS=/results \
    SWARMCOMM_EXPERIMENTS=/opt/swarmcomm/experiments \
    HOME=/tmp
WORKDIR /opt/swarmcomm

# The dependencies first, at the versions container/lock pinned: this layer is rebuilt only
# when container/requirements.txt changes, never for an edit of the source.
COPY container/requirements.txt container/requirements.txt
RUN pip install --no-deps --index-url "$TORCH_INDEX_URL" \
        "torch==$(sed -n 's/^torch==//p' container/requirements.txt)" \
    && pip install -r container/requirements.txt

# Then the package itself (seconds), and what it reads at run time.
COPY pyproject.toml README.md ./
COPY platform ./platform
RUN pip install --no-deps -e .
# The simulator's compiled kernels, once, into the image (numba caches them beside the source):
# a container's first step does not wait for the compiler.
RUN python -c "from swarmcomm.env import compile_kernels; compile_kernels()"
COPY experiments ./experiments
COPY dashboards ./dashboards
COPY results ./results
RUN mkdir -p /results && chmod 1777 /results

# platform ui (MLflow) and platform dashboard (Streamlit)
EXPOSE 5000 8501
VOLUME /results
ENTRYPOINT ["platform"]
CMD ["list"]
